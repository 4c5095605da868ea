//! Every setting the project's own documents, experiments, benchmarks and tests pass still validates under the bounds (they must not refuse what is in use).

use uavsim::config::Range;
use uavsim::SimConfig;

#[test]
fn settings_in_use_validate() {
    let sets: &[&[(&str, &str)]] = &[
        // README's example.
        &[
            ("dt_min.v_max", "30"),
            ("terminal_bonus.kind", "velocity_match"),
            ("evade.guidance", "proportional_navigation"),
            ("substeps", "8"),
        ],
        // Experiments (results/): the earlier, faster interceptors and scenario 3 variants.
        &[("evade.speed.min", "36"), ("evade.speed.max", "45")],
        &[
            ("evade.speed.min", "20"),
            ("evade.speed.max", "25"),
            ("evade.lateral_accel.min", "15"),
            ("evade.lateral_accel.max", "20"),
        ],
        &[
            ("intercept.objective", "defend"),
            ("intercept.arrival_penalty", "100"),
        ],
        &[
            ("intercept.objective", "guard"),
            ("intercept.arrival_penalty", "100"),
        ],
        // The numpy benchmark's small spawn boxes.
        &[
            ("spawn.x", r#"{"min": -40.0, "max": 40.0}"#),
            ("spawn.h", r#"{"min": 1000.0, "max": 1060.0}"#),
        ],
        &[("spawn.h", r#"{"min": 0.0, "max": 40.0}"#)],
        // Server, client and replica tests.
        &[("time_limit.cap", "0.1")],
        &[("time_limit.cap", "0.15")],
        &[("time_limit.cap", "4")],
        &[("time_limit.factor", "0"), ("time_limit.margin", "1.0")],
        &[("time_limit.factor", "0"), ("time_limit.margin", "0.15")],
        &[
            ("time_limit.factor", "0"),
            ("time_limit.margin", "0.5"),
            ("time_limit.cap", "10"),
        ],
        &[
            ("dt_min.v_max", "30"),
            ("dt_min.bound", "thrust"),
            ("spawn.x.min", "-3000"),
        ],
        &[("uav.drag_area", "0")],
        &[("atmosphere.lapse_rate", "0")],
        &[("substeps", "32")],
        &[("substeps", "1")],
    ];
    for set in sets {
        if let Err(e) = SimConfig::default().with_overrides(set.iter().copied()) {
            panic!("{set:?} refused: {e}");
        }
    }
    // The interceptor sweep of sim/examples/evade_feasibility.rs.
    for (v0, v1, a0, a1) in [
        (15.0, 20.0, 20.0, 30.0),
        (20.0, 25.0, 20.0, 30.0),
        (25.0, 30.0, 20.0, 30.0),
        (30.0, 36.0, 15.0, 20.0),
        (36.0, 45.0, 20.0, 30.0),
    ] {
        let mut cfg = SimConfig::default();
        cfg.evade.speed = Range::new(v0, v1);
        cfg.evade.lateral_accel = Range::new(a0, a1);
        cfg.validate().unwrap();
    }
}
