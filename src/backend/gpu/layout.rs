//! Host mirrors of the WGSL uniform and storage structs (`bytemuck::Pod`),
//! generated with their WGSL declarations from one table per struct
//! (`gpu_struct!`): the host `#[repr(C)]` struct, the WGSL `struct` text
//! that [`prelude`] prepends to every module, and the field offsets the
//! layout test compares with naga's, so the three cannot drift apart.
//!
//! Binding numbers are named here too ([`sampler_binding`]) and emitted into
//! the same prelude as WGSL constants, for host and shader to share.

use bytemuck::Pod;

/// A host struct with a WGSL twin generated from the same field table.
pub trait WgslStruct: Pod {
    /// The struct's name, in Rust and WGSL alike.
    const NAME: &'static str;
    /// (WGSL field name, WGSL type, host byte offset) of every field, in
    /// order; padding arrays (names starting with `_`) as one `u32` per word.
    fn fields() -> Vec<(String, String, usize)>;
    /// The WGSL declaration.
    fn wgsl() -> String {
        let mut s = format!("struct {} {{\n", Self::NAME);
        for (name, ty, _) in Self::fields() {
            s.push_str(&format!("    {name}: {ty},\n"));
        }
        s.push_str("}\n");
        s
    }
}

/// A field type a `gpu_struct!` table may use: a 4-byte scalar or an
/// array of them.
pub trait WgslType {
    /// The WGSL scalar, `u32` or `f32`.
    const SCALAR: &'static str;
    /// Scalars in the field.
    const LEN: usize;
}

impl WgslType for u32 {
    const SCALAR: &'static str = "u32";
    const LEN: usize = 1;
}

impl WgslType for f32 {
    const SCALAR: &'static str = "f32";
    const LEN: usize = 1;
}

impl<T: WgslType, const N: usize> WgslType for [T; N] {
    const SCALAR: &'static str = T::SCALAR;
    const LEN: usize = N;
}

/// The WGSL fields of one host field: a scalar; a padding array as
/// scalars `name0, name1, …`; any other array as a `vecN`.
pub fn wgsl_fields<T: WgslType>(name: &str, offset: usize) -> Vec<(String, String, usize)> {
    match T::LEN {
        1 => vec![(name.to_string(), T::SCALAR.to_string(), offset)],
        n if name.starts_with('_') => (0..n)
            .map(|k| (format!("{name}{k}"), T::SCALAR.to_string(), offset + 4 * k))
            .collect(),
        n => vec![(name.to_string(), format!("vec{n}<{}>", T::SCALAR), offset)],
    }
}

/// Declares a host struct and its WGSL twin from one table of fields.
#[macro_export]
macro_rules! gpu_struct {
    ($(#[$meta:meta])* pub struct $name:ident {
        $($(#[$fmeta:meta])* pub $field:ident : $ty:ty),* $(,)?
    }) => {
        $(#[$meta])*
        #[repr(C)]
        #[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
        pub struct $name {
            $($(#[$fmeta])* pub $field: $ty),*
        }
        impl $crate::backend::gpu::layout::WgslStruct for $name {
            const NAME: &'static str = stringify!($name);
            fn fields() -> Vec<(String, String, usize)> {
                let mut out = Vec::new();
                $(out.extend($crate::backend::gpu::layout::wgsl_fields::<$ty>(
                    stringify!($field),
                    std::mem::offset_of!($name, $field),
                ));)*
                out
            }
        }
    };
}

gpu_struct! {
    /// `CountParams` of paths.wgsl, reduce.wgsl and philox_check.wgsl: a
    /// count and an offset, padded to 16 bytes.
    pub struct CountParams {
        /// Members, values or cases.
        pub n: u32,
        /// First element (reductions only).
        pub offset: u32,
        /// Padding.
        pub _pad: [u32; 2],
    }
}

gpu_struct! {
    /// `PairParams` of rollout.wgsl.
    pub struct PairParams {
        /// Designs (rows).
        pub n: u32,
        /// Exogenous samples (columns).
        pub m: u32,
        /// Invocations per row of the 2-D dispatch grid.
        pub row_stride: u32,
        /// 1 to compute gradients.
        pub want_grad: u32,
    }
}

gpu_struct! {
    /// `StressParams` of stress.wgsl.
    pub struct StressParams {
        /// Designs.
        pub n: u32,
        /// Exogenous samples.
        pub m: u32,
        /// Invocations per row of the 2-D dispatch grid.
        pub row_stride: u32,
        /// J*.
        pub threshold: f32,
    }
}

gpu_struct! {
    /// `WindowParams` of the windowed formation jobs (formation_chunk.wgsl):
    /// a batch of pairs advanced over the time steps [t0, t1).
    pub struct WindowParams {
        /// Designs (rows).
        pub n: u32,
        /// Exogenous samples (columns).
        pub m: u32,
        /// Invocations per row of the 2-D dispatch grid.
        pub row_stride: u32,
        /// 1 to write gradients (rollout).
        pub want_grad: u32,
        /// J* (stress).
        pub threshold: f32,
        /// First time step of the window.
        pub t0: u32,
        /// One past the last time step of the window.
        pub t1: u32,
        /// Iterations of the final probe loop (formation_chunk.wgsl).
        pub probe: u32,
        /// Loop bound of eigen.wgsl (the drones n).
        pub loop_n: u32,
        /// Loop bound of the tangent lanes (formation.wgsl).
        pub loop_l: u32,
        /// Padding.
        pub _pad: [u32; 2],
    }
}

gpu_struct! {
    /// `SamplerParams` of sampler.wgsl.
    pub struct SamplerParams {
        /// Chains.
        pub n_chains: u32,
        /// Counterpart members.
        pub n_other: u32,
        /// Steps K.
        pub steps: u32,
        /// Global index of the first step.
        pub step_offset: u32,
        /// 0 MALA, 1 RMH, 2 quench.
        pub kernel: u32,
        /// Seed, low word.
        pub seed_lo: u32,
        /// Seed, high word.
        pub seed_hi: u32,
        /// Philox stream of the proposal noise.
        pub stream_propose: u32,
        /// Philox stream of the accept uniforms.
        pub stream_accept: u32,
        /// Offset added to chain indices.
        pub chain_offset: u32,
        /// Loop bound read by a system's kernels (formation: the drones for
        /// eigen.wgsl), 0 where unused.
        pub loop_n: u32,
        /// Second loop bound (formation: the tangent lanes), 0 where unused.
        pub loop_l: u32,
        /// Step size ε.
        pub eps: f32,
        /// Clipping constant (negative: none).
        pub clip: f32,
        /// τ·L.
        pub weight: f32,
        /// J*.
        pub threshold: f32,
        /// Iterations of the final probe loop (a cut-short dispatch counts
        /// fewer).
        pub probe: u32,
        /// Padding.
        pub _pad_end: [u32; 3],
    }
}

gpu_struct! {
    /// `PhiloxCase` of philox_check.wgsl.
    pub struct PhiloxCase {
        /// (c0, c1, c2, c3).
        pub counter: [u32; 4],
        /// (k0, k1, unused, unused).
        pub key: [u32; 4],
    }
}

gpu_struct! {
    /// `PhiloxOut` of philox_check.wgsl.
    pub struct PhiloxOut {
        /// The four output words.
        pub words: [u32; 4],
        /// Box–Muller normals from words 0 and 1.
        pub normals: [f32; 2],
        /// ln u(word 0).
        pub ln_uniform: f32,
        /// u(word 0).
        pub uniform: f32,
    }
}

/// Binding numbers of the sampler job (sampler.wgsl and each system's pair
/// piece): the host binds its buffers by these names, the shaders declare
/// them by the `SAMPLER_*` constants the prelude emits.
pub mod sampler_binding {
    /// The uniform [`super::SamplerParams`].
    pub const PARAMS: u32 = 0;
    /// The counterpart (search: its paths; formation: its raw parameters).
    pub const COUNTERPART: u32 = 1;
    /// Per-coordinate prior terms.
    pub const PRIOR: u32 = 2;
    /// Chain states.
    pub const STATE: u32 = 3;
    /// ℓ of each chain.
    pub const LOGP: u32 = 4;
    /// Clipped ∇ℓ of each chain.
    pub const GRAD: u32 = 5;
    /// Accepted and non-finite counts.
    pub const COUNTS: u32 = 6;
    /// The flag a cut-short dispatch leaves unset.
    pub const TRUNCATED: u32 = 7;
    /// (WGSL constant, binding) of each, for the prelude.
    pub const ALL: [(&str, u32); 8] = [
        ("SAMPLER_PARAMS", PARAMS),
        ("SAMPLER_COUNTERPART", COUNTERPART),
        ("SAMPLER_PRIOR", PRIOR),
        ("SAMPLER_STATE", STATE),
        ("SAMPLER_LOGP", LOGP),
        ("SAMPLER_GRAD", GRAD),
        ("SAMPLER_COUNTS", COUNTS),
        ("SAMPLER_TRUNCATED", TRUNCATED),
    ];
}

/// The WGSL prelude every module starts with: the declarations of every
/// struct of this table and the named binding numbers.
pub fn prelude() -> String {
    let mut s = String::new();
    for (name, b) in sampler_binding::ALL {
        s.push_str(&format!("const {name}: u32 = {b}u;\n"));
    }
    for decl in [
        CountParams::wgsl(),
        PairParams::wgsl(),
        StressParams::wgsl(),
        WindowParams::wgsl(),
        SamplerParams::wgsl(),
        PhiloxCase::wgsl(),
        PhiloxOut::wgsl(),
    ] {
        s.push_str(&decl);
    }
    s
}
