//! Every setting is a validated, serde-(de)serialisable field; a bad value
//! is refused with its dotted path named; overrides apply by path.

use uavsim::config::{AccelBound, TerminalBonusKind};
use uavsim::{Batch, BatchOptions, ObservationScaling, Role, Scenario, SimConfig, SimError};

#[test]
fn defaults_are_uav_world_md() {
    let c = SimConfig::default();
    assert_eq!(
        (
            c.uav.mass,
            c.uav.inertia,
            c.uav.drag_area,
            c.uav.arm,
            c.uav.max_thrust_sea_level
        ),
        (5.0, 1.25, 0.2, 0.5, 42.0)
    );
    assert_eq!(
        (c.control_period, c.l_stop, c.omega_limit, c.penalty),
        (0.05, 10.0, 20.0, 100.0)
    );
    assert_eq!(
        (c.dt_min.v_max, c.dt_min.a_max, c.dt_min.bound),
        (35.0, 16.8, AccelBound::Acceleration)
    );
    assert_eq!(
        (c.arena.x.min, c.arena.x.max, c.arena.h.min, c.arena.h.max),
        (-5000.0, 5000.0, 0.0, 3000.0)
    );
    assert_eq!(c.atmosphere.gravity, 9.80665);
    c.validate().unwrap();
}

#[test]
fn json_round_trip() {
    let c = SimConfig::default();
    let back: SimConfig = serde_json::from_str(&c.to_json()).unwrap();
    assert_eq!(back, c);
    // Missing fields take their defaults.
    let partial: SimConfig = serde_json::from_str(r#"{"dt_min": {"v_max": 30}}"#).unwrap();
    assert_eq!(partial.dt_min.v_max, 30.0);
    assert_eq!(partial.dt_min.a_max, 16.8);
}

#[test]
fn bad_values_name_their_field() {
    let cases: &[(&str, &str)] = &[
        ("dt_min.v_max", "-1"),
        ("uav.mass", "0"),
        ("substeps", "0"),
        ("spawn.x", r#"{"min": 5, "max": -5}"#),
        ("spawn.h.max", "2900000"),
        ("evade.lead.max", "1.5"),
        ("terminal_bonus.ratio_cap", "0"),
        ("control_period", "2"),
    ];
    let base = SimConfig::default();
    for (path, value) in cases {
        let err = base.with_overrides([(*path, *value)]).unwrap_err();
        assert!(
            err.field.starts_with(path.split('.').next().unwrap()),
            "{path}: error names {:?}",
            err.field
        );
        assert!(err.to_string().contains(&err.field));
    }
}

#[test]
fn unknown_paths_and_wrong_types_are_refused() {
    let base = SimConfig::default();
    let e = base.with_overrides([("dt_min.vmax", "30")]).unwrap_err();
    assert_eq!(e.field, "dt_min.vmax");
    let e = base.with_overrides([("dt_min.v_max", "fast")]).unwrap_err();
    assert_eq!(e.field, "dt_min.v_max");
    let e = base.with_overrides([("dt_min", "3")]).unwrap_err();
    assert_eq!(e.field, "dt_min");
    let e = base
        .with_overrides([("terminal_bonus.kind", "generous")])
        .unwrap_err();
    assert_eq!(e.field, "terminal_bonus.kind");
}

#[test]
fn overrides_apply() {
    let c = SimConfig::default()
        .with_overrides([
            ("dt_min.v_max", "30"),
            ("terminal_bonus.kind", "velocity_match"),
            ("dt_min.bound", "thrust"),
            ("evade.guidance", "proportional_navigation"),
            ("spawn.x.min", "-3000"),
        ])
        .unwrap();
    assert_eq!(c.dt_min.v_max, 30.0);
    assert_eq!(c.terminal_bonus.kind, TerminalBonusKind::VelocityMatch);
    assert_eq!(c.dt_min.bound, AccelBound::Thrust);
    assert_eq!(c.spawn.x.min, -3000.0);
}

#[test]
fn batch_refuses_bad_options() {
    let bad = Batch::new(
        SimConfig::default(),
        BatchOptions::new(Scenario::FlyToPoint, 0, 1),
    );
    assert!(matches!(
        bad,
        Err(SimError::InvalidArgument {
            field: "num_worlds",
            ..
        })
    ));
    let mut opts = BatchOptions::new(Scenario::FlyToPoint, 1, 1);
    opts.agent_roles = vec![Role::Interceptor];
    assert!(matches!(
        Batch::new(SimConfig::default(), opts),
        Err(SimError::NotAnAgentRole { .. })
    ));
    let cfg = SimConfig {
        l_stop: f64::NAN,
        ..SimConfig::default()
    };
    assert!(
        matches!(Batch::new(cfg, BatchOptions::new(Scenario::FlyToPoint, 1, 1)), Err(SimError::Config(e)) if e.field == "l_stop")
    );
}

#[test]
fn normalized_scaling_divides_by_the_published_scales() {
    let mut raw = Batch::new(
        SimConfig::default(),
        BatchOptions::new(Scenario::Evade, 2, 3),
    )
    .unwrap();
    let mut opts = BatchOptions::new(Scenario::Evade, 2, 3);
    opts.scaling = ObservationScaling::Normalized;
    let mut scaled = Batch::new(SimConfig::default(), opts).unwrap();
    raw.reset(None, None).unwrap();
    scaled.reset(None, None).unwrap();
    let scale = scaled.observation_spec().scale.clone();
    for (i, (r, s)) in raw
        .observations(Role::Evader)
        .iter()
        .zip(scaled.observations(Role::Evader))
        .enumerate()
    {
        assert!((r / scale[i % 13] - s).abs() < 1e-12);
    }
    // Observations respect the published bounds.
    let spec = raw.observation_spec();
    for (i, v) in raw.observations(Role::Evader).iter().enumerate() {
        assert!(
            *v >= spec.low[i % 13] && *v <= spec.high[i % 13],
            "obs {i} = {v}"
        );
    }
}
