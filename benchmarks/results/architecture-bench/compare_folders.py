import json, sys, os, re, csv, io
A, B = sys.argv[1], sys.argv[2]
TIMEKEY = re.compile(r'(second|time|elapsed|date|duration|_ms$|per_sec|throughput|version|git|threads|device|driver|started|finished)', re.I)
def norm_json(x):
    if isinstance(x, dict):
        return {k: norm_json(v) for k, v in x.items() if not TIMEKEY.search(k)}
    if isinstance(x, list):
        return [norm_json(v) for v in x]
    return x
def norm_csv(t):
    rows = list(csv.reader(io.StringIO(t)))
    if not rows: return rows
    keep = [i for i, h in enumerate(rows[0]) if not TIMEKEY.search(h)]
    return [[r[i] for i in keep if i < len(r)] for r in rows]
bad = 0; n = 0
for root, _, files in os.walk(A):
    for f in files:
        pa = os.path.join(root, f); rel = os.path.relpath(pa, A); pb = os.path.join(B, rel)
        if f.endswith('.txt') and root == A: continue  # stdout logs
        n += 1
        if not os.path.exists(pb): print("MISSING", rel); bad += 1; continue
        ta, tb = open(pa, errors='replace').read(), open(pb, errors='replace').read()
        if ta == tb: continue
        if f.endswith('.json'):
            try:
                if norm_json(json.loads(ta)) == norm_json(json.loads(tb)): continue
            except Exception as e: pass
        if f.endswith('.csv') and norm_csv(ta) == norm_csv(tb): continue
        bad += 1
        la, lb = ta.splitlines(), tb.splitlines()
        diffs = [(i, x, y) for i, (x, y) in enumerate(zip(la, lb)) if x != y]
        print(f"DIFF {rel}: {len(la)} vs {len(lb)} lines, {len(diffs)} differing; first: {diffs[:2]}"[:600])
for root, _, files in os.walk(B):
    for f in files:
        rel = os.path.relpath(os.path.join(root, f), B)
        if not os.path.exists(os.path.join(A, rel)) and not (f.endswith('.txt') and root == B): print("EXTRA", rel)
print(f"{n} files compared, {bad} differ")
