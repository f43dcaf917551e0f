//! The host mirrors of [`super::layout`] checked against the WGSL structs
//! as naga lays them out (sizes and member offsets), without a GPU.

use super::layout::*;
use crate::backend::gpu::naga_check::check_struct as check;
use crate::backend::gpu::shaders::{self, FormationConsts, Job, SearchConsts};
use crate::scenario::Wrt;
use crate::scenario::formation::{Formation, PRESETS as FORMATIONS};
use crate::scenario::search::{PRESETS, Search};

#[test]
fn generated_declarations_read_as_the_table_says() {
    assert_eq!(
        CountParams::wgsl(),
        "struct CountParams {\n    n: u32,\n    offset: u32,\n    _pad0: u32,\n    \
         _pad1: u32,\n}\n"
    );
    let out = PhiloxOut::fields();
    assert_eq!(out[0].1, "vec4<u32>");
    assert_eq!(out[1].1, "vec2<f32>");
    assert!(prelude().contains("const SAMPLER_TRUNCATED: u32 = 7u;"));
}

#[test]
fn host_and_shader_struct_layouts_match() {
    for p in PRESETS {
        let s = Search::new(p, Search::constants(p)).unwrap();
        for own_seek in [true, false] {
            let c = SearchConsts::of(&s, own_seek);
            check::<SamplerParams>(&c.module(Job::Sampler));
            check::<PairParams>(&c.module(Job::Rollout));
            check::<StressParams>(&c.module(Job::Stress));
            check::<CountParams>(&c.module(Job::Paths));
        }
    }
    check::<CountParams>(&shaders::reduce_module());
    for p in FORMATIONS {
        let f = Formation::new(p, Formation::constants()).unwrap();
        for (wrt, job) in [
            (Wrt::Design, Job::Rollout),
            (Wrt::Exogenous, Job::Rollout),
            (Wrt::None, Job::Stress),
        ] {
            check::<WindowParams>(&FormationConsts::of(&f, wrt).module(job).unwrap());
        }
        for wrt in [Wrt::Design, Wrt::Exogenous] {
            let c = FormationConsts::of(&f, wrt);
            check::<SamplerParams>(&c.module(Job::Sampler).unwrap());
        }
    }
    let pc = shaders::philox_check_module();
    check::<PhiloxCase>(&pc);
    check::<PhiloxOut>(&pc);
    check::<CountParams>(&pc);
}

#[test]
fn the_windowed_state_size_matches_the_host() {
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
}
