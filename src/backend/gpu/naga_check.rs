//! Test support for the WGSL modules, without a GPU: naga validation, and the
//! check that a host `#[repr(C)]` mirror matches a WGSL struct's layout as
//! naga computes it (size and member offsets).

/// Parses and validates a module with naga; panics with naga's report.
pub fn validate(src: &str) -> naga::Module {
    let module = naga::front::wgsl::parse_str(src)
        .unwrap_or_else(|e| panic!("WGSL parse error:\n{}", e.emit_to_string(src)));
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::default(),
    )
    .validate(&module)
    .unwrap_or_else(|e| panic!("WGSL validation error:\n{}", e.emit_to_string(src)));
    module
}

/// (size, member offsets by name) of the WGSL struct `name`, as naga lays it
/// out.
pub fn struct_layout(src: &str, name: &str) -> (u32, Vec<(String, u32)>) {
    let module = naga::front::wgsl::parse_str(src).expect("parse");
    for (_, ty) in module.types.iter() {
        if ty.name.as_deref() == Some(name) {
            if let naga::TypeInner::Struct { members, span } = &ty.inner {
                let m = members
                    .iter()
                    .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
                    .collect();
                return (*span, m);
            }
        }
    }
    panic!("no struct {name}");
}

/// Asserts that WGSL struct `name` in `src` has the host size and the host
/// offset of every listed field.
pub fn check_layout(src: &str, name: &str, size: usize, fields: &[(&str, usize)]) {
    let (span, members) = struct_layout(src, name);
    assert_eq!(span as usize, size, "{name}: WGSL size {span}, host {size}");
    for (f, off) in fields {
        let m = members
            .iter()
            .find(|(n, _)| n == f)
            .unwrap_or_else(|| panic!("{name}.{f} missing in WGSL"));
        assert_eq!(m.1 as usize, *off, "{name}.{f}");
    }
}
