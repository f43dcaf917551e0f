//! Test support for the WGSL modules, without a GPU: naga validation, and the
//! check that a host `#[repr(C)]` mirror matches a WGSL struct's layout as
//! naga computes it (size and member offsets).

use super::layout::WgslStruct;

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

/// Asserts that naga lays out the WGSL twin of `T` in `src` as the host
/// does: the size and every field's offset, both from `T`'s one table
/// ([`crate::gpu_struct!`]).
pub fn check_struct<T: WgslStruct>(src: &str) {
    let (span, members) = struct_layout(src, T::NAME);
    assert_eq!(span as usize, std::mem::size_of::<T>(), "{} size", T::NAME);
    let fields = T::fields();
    assert_eq!(members.len(), fields.len(), "{} fields", T::NAME);
    for ((name, _, off), (m, moff)) in fields.iter().zip(&members) {
        assert_eq!((name, *off), (m, *moff as usize), "{}.{name}", T::NAME);
    }
}
