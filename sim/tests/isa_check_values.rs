//! The atmosphere reproduces the ISA check values (the ISA tables).

use uavsim::atmosphere::{density, thrust_ratio, LocalAtmosphere};
use uavsim::config::AtmosphereParams;

#[test]
fn density_check_values() {
    let p = AtmosphereParams::default();
    for (h, rho) in [
        (0.0, 1.225),
        (1000.0, 1.11164),
        (2000.0, 1.00649),
        (3000.0, 0.90912),
    ] {
        let got = density(&p, h);
        assert!((got - rho).abs() < 1e-5, "rho({h}) = {got}, want {rho}");
    }
}

#[test]
fn sea_level_density_from_the_gas_law() {
    // 101325 / (287.0531 * 288.15) = 1.224999
    let p = AtmosphereParams::default();
    assert!((density(&p, 0.0) - 101325.0 / (287.0531 * 288.15)).abs() < 2e-6);
}

#[test]
fn thrust_ratio_check_values() {
    let p = AtmosphereParams::default();
    for (h, r) in [
        (0.0, 1.0),
        (1000.0, 0.96815),
        (2000.0, 0.93661),
        (3000.0, 0.90538),
    ] {
        let got = thrust_ratio(&p, h);
        assert!(
            (got - r).abs() < 1e-5,
            "thrust ratio({h}) = {got}, want {r}"
        );
    }
}

#[test]
fn local_expansion_matches_the_exact_formula() {
    // The integrator's series expansion must agree with powf to ~1 ulp over
    // a control period's height change.
    let p = AtmosphereParams::default();
    for h0 in [0.0, 500.0, 1500.0, 2999.0] {
        let local = LocalAtmosphere::new(&p, h0);
        for dh in [-5.0, -1.0, 0.0, 0.3, 2.5, 5.0] {
            let (rho, ratio) = local.at(h0 + dh);
            let want_rho = density(&p, h0 + dh);
            let want_ratio = thrust_ratio(&p, h0 + dh);
            assert!(
                (rho - want_rho).abs() <= 1e-14 * want_rho,
                "rho at {h0}+{dh}: {rho} vs {want_rho}"
            );
            assert!(
                (ratio - want_ratio).abs() <= 1e-14,
                "ratio at {h0}+{dh}: {ratio} vs {want_ratio}"
            );
        }
    }
}
