//! The layer order of the library, checked from its source text.
//!
//! Every file under `src/` is read; every `crate::`, `super::` and `self::`
//! path (in `use` items, nested `{...}` groups and multi-line uses included,
//! and inline paths such as `crate::report::write_atomic(...)`) is resolved to
//! the module it names. From those edges the test fails, naming the file, the
//! line and the path, when
//!
//! * a module imports from a module of a higher layer (the table [`LAYERS`],
//!   bottom to top, as in ARCHITECTURE.md), or
//! * sibling modules anywhere in the tree form a cycle (e.g. `algo::radium`
//!   and `algo::baselines` importing each other, or `backend` and `sample`).
//!
//! Comments, string and character literals do not count. A module importing
//! its own ancestor or descendant is not an edge between siblings.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The layers, bottom to top: a module may import only from its own layer
/// or below.
const LAYERS: &[&[&str]] = &[
    // L0: pure building blocks and statistics.
    &["error", "rng", "ad", "optim", "stats", "budget", "dist"],
    // L1
    &["config", "prior", "flow", "nn"],
    // L2: systems and their languages.
    &["scenario", "stl", "power", "render"],
    // L3: evaluation, the cost matrix with gradients the samplers need.
    &["eval"],
    // L4: sampler phases generic over evaluation.
    &["sample"],
    // L5: engines (evaluation and optional fused phases).
    &["backend"],
    // L6: algorithms over engines.
    &["algo", "predict", "diagnose"],
    // L7: files and pictures.
    &["report", "plot"],
    // L8: every built-in system by name and its capabilities.
    &["registry"],
    // L9: the command line.
    &["cli"],
];

/// Edges tolerated while the code that removes them is being merged:
/// (importing module prefix, imported module prefix). Each entry must still
/// match an edge; a stale one fails the test so that it gets deleted.
const PENDING: &[(&str, &str)] = &[];

/// A module path, e.g. `["algo", "radium"]`; empty for the crate root.
type Module = Vec<String>;
/// Tokens with their line numbers.
type Tokens = Vec<(Tok, usize)>;
/// A path as written and the line it is on.
type Named = (Vec<String>, usize);

/// One resolved path: who names which module, and where.
#[derive(Clone, Debug)]
struct Edge {
    from: Vec<String>,
    to: Vec<String>,
    file: String,
    line: usize,
    path: String,
}

fn show(m: &[String]) -> String {
    if m.is_empty() {
        "crate".into()
    } else {
        m.join("::")
    }
}

fn starts_with(m: &[String], prefix: &str) -> bool {
    let p: Vec<&str> = prefix.split("::").collect();
    m.len() >= p.len() && m.iter().zip(&p).all(|(a, b)| a == b)
}

/// The module a file under `src/` defines: `a/b.rs` and `a/b/mod.rs` are
/// `a::b`; `lib.rs` is the crate root.
fn module_of(rel: &str) -> Vec<String> {
    let rel = rel.strip_suffix(".rs").expect("a .rs file");
    let mut segs: Vec<String> = rel.split('/').map(String::from).collect();
    if matches!(segs.last().map(String::as_str), Some("mod" | "lib")) {
        segs.pop();
    }
    segs
}

/// The source text with comments and string/char literals blanked (lines
/// kept, so line numbers survive).
fn strip(src: &str) -> String {
    let c: Vec<char> = src.chars().collect();
    let mut out = String::with_capacity(src.len());
    let ident = |ch: char| ch.is_alphanumeric() || ch == '_';
    let blank = |out: &mut String, s: &[char]| {
        for &ch in s {
            out.push(if ch == '\n' { '\n' } else { ' ' });
        }
    };
    let mut i = 0;
    while i < c.len() {
        let prev = if i > 0 { Some(c[i - 1]) } else { None };
        let starts_token = prev.is_none_or(|p| !ident(p));
        // Line comment.
        if c[i] == '/' && c.get(i + 1) == Some(&'/') {
            let end = c[i..]
                .iter()
                .position(|&x| x == '\n')
                .map_or(c.len(), |p| i + p);
            blank(&mut out, &c[i..end]);
            i = end;
            continue;
        }
        // Block comment, nested.
        if c[i] == '/' && c.get(i + 1) == Some(&'*') {
            let (mut j, mut depth) = (i + 2, 1);
            while j < c.len() && depth > 0 {
                if c[j] == '/' && c.get(j + 1) == Some(&'*') {
                    depth += 1;
                    j += 2;
                } else if c[j] == '*' && c.get(j + 1) == Some(&'/') {
                    depth -= 1;
                    j += 2;
                } else {
                    j += 1;
                }
            }
            blank(&mut out, &c[i..j.min(c.len())]);
            i = j;
            continue;
        }
        // Raw string: r"..", r#".."#, br"..".
        let raw_at = if c[i] == 'r' && starts_token {
            Some(i + 1)
        } else if c[i] == 'b' && c.get(i + 1) == Some(&'r') && starts_token {
            Some(i + 2)
        } else {
            None
        };
        if let Some(mut j) = raw_at {
            let mut hashes = 0;
            while c.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if c.get(j) == Some(&'"') {
                j += 1;
                loop {
                    if j >= c.len() {
                        break;
                    }
                    if c[j] == '"' && (0..hashes).all(|h| c.get(j + 1 + h) == Some(&'#')) {
                        j += 1 + hashes;
                        break;
                    }
                    j += 1;
                }
                blank(&mut out, &c[i..j.min(c.len())]);
                i = j;
                continue;
            }
        }
        // String.
        if c[i] == '"' {
            let mut j = i + 1;
            while j < c.len() && c[j] != '"' {
                j += if c[j] == '\\' { 2 } else { 1 };
            }
            let end = (j + 1).min(c.len());
            blank(&mut out, &c[i..end]);
            i = end;
            continue;
        }
        // Char literal (a lifetime `'a` is left alone).
        if c[i] == '\'' {
            let end = if c.get(i + 1) == Some(&'\\') {
                let mut j = i + 2;
                while j < c.len() && c[j] != '\'' {
                    j += 1;
                }
                Some(j + 1)
            } else if c.get(i + 2) == Some(&'\'') {
                Some(i + 3)
            } else {
                None
            };
            if let Some(end) = end {
                let end = end.min(c.len());
                blank(&mut out, &c[i..end]);
                i = end;
                continue;
            }
        }
        out.push(c[i]);
        i += 1;
    }
    out
}

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Ident(String),
    PathSep,
    Punct(char),
}

fn tokens(text: &str) -> Vec<(Tok, usize)> {
    let c: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let (mut i, mut line) = (0, 1);
    while i < c.len() {
        let ch = c[i];
        if ch == '\n' {
            line += 1;
            i += 1;
        } else if ch.is_whitespace() {
            i += 1;
        } else if ch.is_alphabetic() || ch == '_' {
            let mut j = i;
            while j < c.len() && (c[j].is_alphanumeric() || c[j] == '_') {
                j += 1;
            }
            let mut word: String = c[i..j].iter().collect();
            // Raw identifier r#name.
            if word == "r" && c.get(j) == Some(&'#') {
                let mut k = j + 1;
                while k < c.len() && (c[k].is_alphanumeric() || c[k] == '_') {
                    k += 1;
                }
                word = c[j + 1..k].iter().collect();
                j = k;
            }
            out.push((Tok::Ident(word), line));
            i = j;
        } else if ch == ':' && c.get(i + 1) == Some(&':') {
            out.push((Tok::PathSep, line));
            i += 2;
        } else {
            out.push((Tok::Punct(ch), line));
            i += 1;
        }
    }
    out
}

/// Parses a use tree starting at `toks[i]` under `prefix`; pushes every leaf
/// path (a glob or `self` names the prefix itself) and returns the index
/// after the tree.
fn use_tree(
    toks: &[(Tok, usize)],
    mut i: usize,
    mut prefix: Vec<String>,
    out: &mut Vec<(Vec<String>, usize)>,
) -> usize {
    if toks.get(i).map(|t| &t.0) == Some(&Tok::PathSep) {
        i += 1;
    }
    loop {
        match toks.get(i).map(|t| &t.0) {
            Some(Tok::Ident(w)) if w == "self" && !prefix.is_empty() => {
                out.push((prefix.clone(), toks[i].1));
                i += 1;
            }
            Some(Tok::Ident(w)) => {
                prefix.push(w.clone());
                let at = toks[i].1;
                i += 1;
                if toks.get(i).map(|t| &t.0) == Some(&Tok::PathSep) {
                    i += 1;
                    continue;
                }
                out.push((prefix.clone(), at));
            }
            Some(Tok::Punct('*')) => {
                out.push((prefix.clone(), toks[i].1));
                i += 1;
            }
            Some(Tok::Punct('{')) => {
                i += 1;
                loop {
                    match toks.get(i).map(|t| &t.0) {
                        Some(Tok::Punct('}')) => {
                            i += 1;
                            break;
                        }
                        Some(Tok::Punct(',')) => i += 1,
                        None => break,
                        _ => i = use_tree(toks, i, prefix.clone(), out),
                    }
                }
            }
            _ => {}
        }
        break;
    }
    // `as name`
    if let Some(Tok::Ident(w)) = toks.get(i).map(|t| &t.0) {
        if w == "as" {
            i += 2;
        }
    }
    i
}

/// Resolves `path` (starting with `crate`, `super` or `self`), named inside
/// module `at`, to the longest known module it reaches.
fn resolve(at: &[String], path: &[String], known: &BTreeSet<Vec<String>>) -> Option<Vec<String>> {
    let mut m: Vec<String> = match path.first().map(String::as_str) {
        Some("crate") => Vec::new(),
        Some("self") => at.to_vec(),
        Some("super") => at.to_vec(),
        _ => return None,
    };
    let mut rest = path;
    if rest[0] == "crate" || rest[0] == "self" {
        rest = &rest[1..];
    }
    while rest.first().map(String::as_str) == Some("super") {
        m.pop()?;
        rest = &rest[1..];
    }
    for seg in rest {
        let mut next = m.clone();
        next.push(seg.clone());
        if known.contains(&next) {
            m = next;
        } else {
            break;
        }
    }
    Some(m)
}

/// Every module of the sources (file modules and inline `mod name { }`) and
/// every resolved edge between them.
fn edges(files: &[(String, String)]) -> (BTreeSet<Vec<String>>, Vec<Edge>) {
    let stripped: Vec<(String, Module, Tokens)> = files
        .iter()
        .map(|(rel, src)| (rel.clone(), module_of(rel), tokens(&strip(src))))
        .collect();
    // Pass 1: the modules.
    let mut known = BTreeSet::new();
    let mut raw: Vec<(String, Module, Vec<Named>)> = Vec::new();
    for (rel, file_mod, toks) in &stripped {
        known.insert(file_mod.clone());
        let mut scope: Vec<(String, usize)> = Vec::new();
        let mut depth = 0usize;
        let mut paths: Vec<(Module, Vec<String>, usize)> = Vec::new();
        let current = |scope: &[(String, usize)]| {
            let mut m = file_mod.clone();
            m.extend(scope.iter().map(|s| s.0.clone()));
            m
        };
        let mut i = 0;
        while i < toks.len() {
            match &toks[i].0 {
                Tok::Ident(w) if w == "mod" => {
                    if let (Some((Tok::Ident(name), _)), Some((Tok::Punct('{'), _))) =
                        (toks.get(i + 1), toks.get(i + 2))
                    {
                        scope.push((name.clone(), depth));
                        depth += 1;
                        known.insert(current(&scope));
                        i += 3;
                        continue;
                    }
                }
                Tok::Ident(w) if w == "use" => {
                    let mut leaves = Vec::new();
                    let end = use_tree(toks, i + 1, Vec::new(), &mut leaves);
                    for (p, l) in leaves {
                        paths.push((current(&scope), p, l));
                    }
                    i = end.max(i + 1);
                    continue;
                }
                Tok::Ident(w)
                    if (w == "crate" || w == "super" || w == "self")
                        && toks.get(i + 1).map(|t| &t.0) == Some(&Tok::PathSep)
                        && (i == 0 || toks[i - 1].0 != Tok::PathSep) =>
                {
                    let line = toks[i].1;
                    let mut p = vec![w.clone()];
                    let mut j = i + 1;
                    while toks.get(j).map(|t| &t.0) == Some(&Tok::PathSep) {
                        match toks.get(j + 1).map(|t| &t.0) {
                            Some(Tok::Ident(s)) => {
                                p.push(s.clone());
                                j += 2;
                            }
                            _ => break,
                        }
                    }
                    paths.push((current(&scope), p, line));
                    i = j;
                    continue;
                }
                Tok::Punct('{') => depth += 1,
                Tok::Punct('}') => {
                    depth = depth.saturating_sub(1);
                    if scope.last().is_some_and(|s| s.1 == depth) {
                        scope.pop();
                    }
                }
                _ => {}
            }
            i += 1;
        }
        let mut by_mod: BTreeMap<Module, Vec<Named>> = BTreeMap::new();
        for (m, p, l) in paths {
            by_mod.entry(m).or_default().push((p, l));
        }
        for (m, ps) in by_mod {
            raw.push((rel.clone(), m, ps));
        }
    }
    // Pass 2: resolve.
    let mut out = Vec::new();
    for (rel, m, ps) in raw {
        for (p, line) in ps {
            if !matches!(p[0].as_str(), "crate" | "super" | "self") {
                continue;
            }
            if let Some(to) = resolve(&m, &p, &known) {
                out.push(Edge {
                    from: m.clone(),
                    to,
                    file: rel.clone(),
                    line,
                    path: p.join("::"),
                });
            }
        }
    }
    (known, out)
}

fn is_prefix(a: &[String], b: &[String]) -> bool {
    a.len() <= b.len() && a == &b[..a.len()]
}

/// The layer of a module: that of its top-level module.
fn layer(m: &[String]) -> Option<usize> {
    let top = m.first()?;
    LAYERS.iter().position(|l| l.contains(&top.as_str()))
}

/// The problems found: upward imports and sibling cycles, each with its
/// evidence; also the tolerated entries that matched nothing.
fn check(files: &[(String, String)], pending: &[(&str, &str)]) -> Vec<String> {
    let (known, all) = edges(files);
    let mut problems = Vec::new();
    for m in &known {
        if !m.is_empty() && layer(m).is_none() {
            problems.push(format!(
                "module {} is in no layer: add it to LAYERS in tests/layers.rs",
                m[0]
            ));
        }
    }
    let mut used = vec![false; pending.len()];
    let tolerated = |e: &Edge, used: &mut Vec<bool>| {
        for (k, (a, b)) in pending.iter().enumerate() {
            if starts_with(&e.from, a) && starts_with(&e.to, b) {
                used[k] = true;
                return true;
            }
        }
        false
    };
    let mut sibling: BTreeMap<(Vec<String>, Vec<String>), Vec<&Edge>> = BTreeMap::new();
    for e in &all {
        if is_prefix(&e.to, &e.from) || is_prefix(&e.from, &e.to) {
            continue;
        }
        if tolerated(e, &mut used) {
            continue;
        }
        if let (Some(lf), Some(lt)) = (layer(&e.from), layer(&e.to)) {
            if lt > lf {
                problems.push(format!(
                    "{}:{}: {} (layer {lf}) imports {} (layer {lt}, above it) via `{}`",
                    e.file,
                    e.line,
                    show(&e.from),
                    show(&e.to),
                    e.path
                ));
            }
        }
        let k = e.from.iter().zip(&e.to).take_while(|(a, b)| a == b).count();
        let (a, b) = (e.from[..=k].to_vec(), e.to[..=k].to_vec());
        sibling.entry((a, b)).or_default().push(e);
    }
    for (k, u) in used.iter().enumerate() {
        if !u {
            problems.push(format!(
                "tolerated edge {} -> {} no longer exists: delete it from PENDING",
                pending[k].0, pending[k].1
            ));
        }
    }
    // Cycles: strongly connected components of the sibling graph.
    let nodes: BTreeSet<Vec<String>> = sibling
        .keys()
        .flat_map(|(a, b)| [a.clone(), b.clone()])
        .collect();
    let nodes: Vec<Vec<String>> = nodes.into_iter().collect();
    let index = |m: &Vec<String>| nodes.binary_search(m).unwrap();
    let mut adj = vec![Vec::new(); nodes.len()];
    for (a, b) in sibling.keys() {
        adj[index(a)].push(index(b));
    }
    for comp in components(&adj) {
        if comp.len() < 2 {
            continue;
        }
        let mut names: Vec<String> = comp.iter().map(|&i| show(&nodes[i])).collect();
        names.sort();
        let mut msg = format!("sibling modules form a cycle: {}", names.join(", "));
        // One shortest cycle through the component's first module, each hop
        // with the first place that makes it.
        let start = *comp.iter().min().unwrap();
        let mut prev = vec![usize::MAX; nodes.len()];
        let mut queue = std::collections::VecDeque::from([start]);
        let mut last = None;
        while let Some(v) = queue.pop_front() {
            for &w in &adj[v] {
                if !comp.contains(&w) {
                    continue;
                }
                if w == start {
                    last = Some(v);
                    queue.clear();
                    break;
                }
                if prev[w] == usize::MAX {
                    prev[w] = v;
                    queue.push_back(w);
                }
            }
        }
        let mut hops = vec![(last.unwrap(), start)];
        while hops[0].0 != start {
            let v = hops[0].0;
            hops.insert(0, (prev[v], v));
        }
        for (a, b) in hops {
            let es = &sibling[&(nodes[a].clone(), nodes[b].clone())];
            let e = es[0];
            msg.push_str(&format!(
                "\n    {}:{}: {} -> {} via `{}`{}",
                e.file,
                e.line,
                show(&nodes[a]),
                show(&nodes[b]),
                e.path,
                if es.len() > 1 {
                    format!(" (and {} more)", es.len() - 1)
                } else {
                    String::new()
                }
            ));
        }
        problems.push(msg);
    }
    problems
}

/// Tarjan's strongly connected components.
fn components(adj: &[Vec<usize>]) -> Vec<Vec<usize>> {
    struct St<'a> {
        adj: &'a [Vec<usize>],
        index: Vec<Option<usize>>,
        low: Vec<usize>,
        on: Vec<bool>,
        stack: Vec<usize>,
        next: usize,
        out: Vec<Vec<usize>>,
    }
    fn visit(s: &mut St, v: usize) {
        s.index[v] = Some(s.next);
        s.low[v] = s.next;
        s.next += 1;
        s.stack.push(v);
        s.on[v] = true;
        for k in 0..s.adj[v].len() {
            let w = s.adj[v][k];
            match s.index[w] {
                None => {
                    visit(s, w);
                    s.low[v] = s.low[v].min(s.low[w]);
                }
                Some(iw) if s.on[w] => s.low[v] = s.low[v].min(iw),
                _ => {}
            }
        }
        if Some(s.low[v]) == s.index[v] {
            let mut comp = Vec::new();
            while let Some(w) = s.stack.pop() {
                s.on[w] = false;
                comp.push(w);
                if w == v {
                    break;
                }
            }
            s.out.push(comp);
        }
    }
    let n = adj.len();
    let mut s = St {
        adj,
        index: vec![None; n],
        low: vec![0; n],
        on: vec![false; n],
        stack: Vec::new(),
        next: 0,
        out: Vec::new(),
    };
    for v in 0..n {
        if s.index[v].is_none() {
            visit(&mut s, v);
        }
    }
    s.out
}

fn read_tree(root: &Path, dir: &Path, out: &mut Vec<(String, String)>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            read_tree(root, &p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            let rel = p
                .strip_prefix(root)
                .unwrap()
                .to_string_lossy()
                .replace('\\', "/");
            // The binary's root is a crate of its own (it names `failmode::`).
            if rel == "main.rs" {
                continue;
            }
            let text = std::fs::read_to_string(&p).unwrap();
            out.push((rel, text));
        }
    }
}

#[test]
fn no_module_imports_upward_and_no_sibling_cycle() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    read_tree(&root, &root, &mut files);
    assert!(
        files.len() > 50,
        "read only {} files under src/",
        files.len()
    );
    let problems = check(&files, PENDING);
    assert!(
        problems.is_empty(),
        "{} layer problem(s):\n{}",
        problems.len(),
        problems.join("\n")
    );
}

fn fake(files: &[(&str, &str)]) -> Vec<(String, String)> {
    files
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect()
}

#[test]
fn resolver_follows_groups_multiline_uses_inline_paths_and_super() {
    let files = fake(&[
        ("lib.rs", "pub mod a; pub mod b; pub mod c;"),
        (
            "a/mod.rs",
            "use crate::{\n    b::{self, x::Y},\n    c::*,\n};\npub mod inner;",
        ),
        ("a/inner.rs", "fn f() { super::super::c::go(); }"),
        ("b/mod.rs", "pub mod x;"),
        ("b/x.rs", "pub struct Y;"),
        (
            "c.rs",
            "pub fn go() {}\n#[cfg(test)]\nmod tests {\n    use super::*;\n    fn t() { crate::error::fail() }\n}",
        ),
        ("error.rs", "pub fn fail() {}"),
    ]);
    let (known, es) = edges(&files);
    assert!(known.contains(&vec!["c".to_string(), "tests".to_string()]));
    let got: BTreeSet<(String, String, usize)> = es
        .iter()
        .map(|e| (show(&e.from), show(&e.to), e.line))
        .collect();
    for want in [
        ("a", "b", 2),
        ("a", "b::x", 2),
        ("a", "c", 3),
        ("a::inner", "c", 1),
        ("c::tests", "c", 4),
        ("c::tests", "error", 5),
    ] {
        assert!(
            got.contains(&(want.0.into(), want.1.into(), want.2)),
            "missing {want:?} in {got:?}"
        );
    }
}

#[test]
fn comments_strings_and_chars_do_not_count() {
    let files = fake(&[
        ("lib.rs", ""),
        (
            "stats/mod.rs",
            concat!(
                "// use crate::cli::x;\n",
                "/* crate::cli::y /* nested */ crate::cli::z */\n",
                "/// [`crate::cli`]\n",
                "const A: &str = \"crate::cli::w\";\n",
                "const B: &str = r#\"crate::cli \"# ;\n",
                "const C: char = '\"'; fn f<'a>(x: &'a str) {}\n",
                "const D: &str = \"crate::cli\";\n",
            ),
        ),
        ("cli/mod.rs", ""),
    ]);
    let (_, es) = edges(&files);
    assert!(es.is_empty(), "{es:?}");
    assert!(check(&files, &[]).is_empty());
}

#[test]
fn a_fake_cycle_and_an_upward_import_are_caught() {
    let files = fake(&[
        ("lib.rs", ""),
        ("algo/mod.rs", "pub mod radium; pub mod baselines;"),
        ("algo/radium.rs", "fn r() { super::baselines::run() }"),
        (
            "algo/baselines.rs",
            "use crate::algo::radium::{Opts, draw};",
        ),
        ("sample/mod.rs", "use crate::backend::Engine;"),
        ("backend/mod.rs", "use crate::sample::Chains;"),
    ]);
    let problems = check(&files, &[]);
    let text = problems.join("\n");
    assert!(
        text.contains("cycle: algo::baselines, algo::radium"),
        "{text}"
    );
    assert!(
        text.contains(
            "algo/radium.rs:1: algo::radium -> algo::baselines via `super::baselines::run`"
        ),
        "{text}"
    );
    assert!(
        text.contains("sample/mod.rs:1: sample (layer 4) imports backend (layer 5"),
        "{text}"
    );
    assert!(text.contains("cycle: backend, sample"), "{text}");
    // Tolerating one edge of each breaks both cycles and the upward import.
    let ok = check(
        &files,
        &[("algo::baselines", "algo::radium"), ("sample", "backend")],
    );
    assert!(ok.is_empty(), "{ok:?}");
    // A tolerated edge that no longer exists is reported.
    let stale = check(
        &files,
        &[
            ("algo::baselines", "algo::radium"),
            ("sample", "backend"),
            ("stats", "cli"),
        ],
    );
    assert_eq!(stale.len(), 1, "{stale:?}");
    assert!(stale[0].contains("stats -> cli"));
}
