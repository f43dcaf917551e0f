//! Host mirrors of the WGSL uniform and storage structs (`bytemuck::Pod`),
//! tested field by field against the offsets naga computes for the shaders.

use bytemuck::{Pod, Zeroable};

/// `PathsParams` of paths.wgsl and `ReduceParams` of reduce.wgsl /
/// philox_check.wgsl: a count and an offset, padded to 16 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct CountParams {
    /// Members, values or cases.
    pub n: u32,
    /// First element (reductions only).
    pub offset: u32,
    /// Padding.
    pub _pad: [u32; 2],
}

/// `PairParams` of rollout.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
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

/// `StressParams` of stress.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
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

/// `WindowParams` of the windowed formation jobs (formation_chunk.wgsl): a
/// batch of pairs advanced over the time steps [t0, t1).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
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

/// `SamplerParams` of sampler.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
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

/// `PhiloxCase` of philox_check.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct PhiloxCase {
    /// (c0, c1, c2, c3).
    pub counter: [u32; 4],
    /// (k0, k1, unused, unused).
    pub key: [u32; 4],
}

/// `PhiloxOut` of philox_check.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::gpu::naga_check::check_layout as check;
    use crate::backend::gpu::shaders::{self, Job, SearchConsts};
    use crate::scenario::search::{PRESETS, Search};
    use std::mem::{offset_of, size_of};

    #[test]
    fn host_and_shader_struct_layouts_match() {
        let s = Search::new(&PRESETS[0], Search::constants(&PRESETS[0])).unwrap();
        let c = SearchConsts::of(&s, false);
        check(
            &c.module(Job::Sampler),
            "SamplerParams",
            size_of::<SamplerParams>(),
            &[
                ("n_chains", offset_of!(SamplerParams, n_chains)),
                ("n_other", offset_of!(SamplerParams, n_other)),
                ("steps", offset_of!(SamplerParams, steps)),
                ("step_offset", offset_of!(SamplerParams, step_offset)),
                ("kernel", offset_of!(SamplerParams, kernel)),
                ("seed_lo", offset_of!(SamplerParams, seed_lo)),
                ("seed_hi", offset_of!(SamplerParams, seed_hi)),
                ("stream_propose", offset_of!(SamplerParams, stream_propose)),
                ("stream_accept", offset_of!(SamplerParams, stream_accept)),
                ("chain_offset", offset_of!(SamplerParams, chain_offset)),
                ("loop_n", offset_of!(SamplerParams, loop_n)),
                ("loop_l", offset_of!(SamplerParams, loop_l)),
                ("eps", offset_of!(SamplerParams, eps)),
                ("clip", offset_of!(SamplerParams, clip)),
                ("weight", offset_of!(SamplerParams, weight)),
                ("threshold", offset_of!(SamplerParams, threshold)),
                ("probe", offset_of!(SamplerParams, probe)),
            ],
        );
        check(
            &c.module(Job::Rollout),
            "PairParams",
            size_of::<PairParams>(),
            &[
                ("n", offset_of!(PairParams, n)),
                ("m", offset_of!(PairParams, m)),
                ("row_stride", offset_of!(PairParams, row_stride)),
                ("want_grad", offset_of!(PairParams, want_grad)),
            ],
        );
        check(
            &c.module(Job::Stress),
            "StressParams",
            size_of::<StressParams>(),
            &[
                ("n", offset_of!(StressParams, n)),
                ("m", offset_of!(StressParams, m)),
                ("row_stride", offset_of!(StressParams, row_stride)),
                ("threshold", offset_of!(StressParams, threshold)),
            ],
        );
        check(
            &c.module(Job::Paths),
            "PathsParams",
            size_of::<CountParams>(),
            &[("members", offset_of!(CountParams, n))],
        );
        check(
            &shaders::reduce_module(),
            "ReduceParams",
            size_of::<CountParams>(),
            &[
                ("n", offset_of!(CountParams, n)),
                ("offset", offset_of!(CountParams, offset)),
            ],
        );
        use crate::backend::gpu::shaders::FormationConsts;
        use crate::scenario::Wrt;
        use crate::scenario::formation::{Formation, PRESETS as FORMATIONS};
        let f = Formation::new(&FORMATIONS[0], Formation::constants()).unwrap();
        for (wrt, job) in [
            (Wrt::Design, Job::Rollout),
            (Wrt::Exogenous, Job::Rollout),
            (Wrt::None, Job::Stress),
        ] {
            check(
                &FormationConsts::of(&f, wrt).module(job).unwrap(),
                "WindowParams",
                size_of::<WindowParams>(),
                &[
                    ("n", offset_of!(WindowParams, n)),
                    ("m", offset_of!(WindowParams, m)),
                    ("row_stride", offset_of!(WindowParams, row_stride)),
                    ("want_grad", offset_of!(WindowParams, want_grad)),
                    ("threshold", offset_of!(WindowParams, threshold)),
                    ("t0", offset_of!(WindowParams, t0)),
                    ("t1", offset_of!(WindowParams, t1)),
                    ("probe", offset_of!(WindowParams, probe)),
                    ("loop_n", offset_of!(WindowParams, loop_n)),
                    ("loop_l", offset_of!(WindowParams, loop_l)),
                ],
            );
        }
        // The rollout state kept between windows: SW of formation.wgsl (as
        // naga evaluates it) against the host's buffer size, every preset
        // and derivative.
        for p in FORMATIONS {
            let f = Formation::new(p, Formation::constants()).unwrap();
            for (wrt, job) in [
                (Wrt::None, Job::Stress),
                (Wrt::Design, Job::Rollout),
                (Wrt::Exogenous, Job::Rollout),
            ] {
                let c = FormationConsts::of(&f, wrt);
                let m = naga::front::wgsl::parse_str(&c.module(job).unwrap()).unwrap();
                let sw = m
                    .constants
                    .iter()
                    .find(|(_, k)| k.name.as_deref() == Some("SW"))
                    .map(|(_, k)| &m.global_expressions[k.init])
                    .expect("const SW");
                let naga::Expression::Literal(naga::Literal::U32(sw)) = sw else {
                    panic!("SW is not a u32 literal: {sw:?}");
                };
                assert_eq!(*sw as usize, c.state_floats(), "{} {wrt:?}", p.name);
            }
        }
        // The sampler module of formation declares the same SamplerParams.
        let fs = FormationConsts::of(&f, Wrt::Exogenous)
            .module(Job::Sampler)
            .unwrap();
        let (span, _) = crate::backend::gpu::naga_check::struct_layout(&fs, "SamplerParams");
        assert_eq!(span as usize, size_of::<SamplerParams>());
        let pc = shaders::philox_check_module();
        check(
            &pc,
            "PhiloxCase",
            size_of::<PhiloxCase>(),
            &[
                ("counter", offset_of!(PhiloxCase, counter)),
                ("key", offset_of!(PhiloxCase, key)),
            ],
        );
        check(
            &pc,
            "PhiloxOut",
            size_of::<PhiloxOut>(),
            &[
                ("words", offset_of!(PhiloxOut, words)),
                ("normals", offset_of!(PhiloxOut, normals)),
                ("ln_uniform", offset_of!(PhiloxOut, ln_uniform)),
                ("uniform", offset_of!(PhiloxOut, uniform)),
            ],
        );
    }
}
