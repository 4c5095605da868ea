//! The sim's own baseline pilot and Bezier curve, for the Python code that
//! needs them outside a session (behaviour-cloning labels, the pilot's
//! evaluation, trajectory plots), so that Python carries no port of either
//! and always flies the model of the session's own settings.

use nalgebra::Vector2;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use uavsim::{Role, SimConfig, ACTION_SIZE, OBS_SIZE};

/// `uavsim::Pilot` for one world configuration.
#[pyclass(frozen, module = "uavsim_native")]
pub struct Pilot {
    inner: uavsim::Pilot,
}

#[pymethods]
impl Pilot {
    /// A pilot for the settings in `config_json` (a session spec's
    /// `config_json`; `"{}"` is the defaults). Invalid settings raise
    /// ValueError with the sim's own message.
    #[new]
    fn new(config_json: &str) -> PyResult<Self> {
        let cfg: SimConfig = serde_json::from_str(config_json)
            .map_err(|e| PyValueError::new_err(format!("bad config_json: {e}")))?;
        cfg.validate()
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(Self {
            inner: uavsim::Pilot::new(&cfg),
        })
    }

    /// Rotor commands for `role` ("evader" or "interceptor"): `obs` is N rows
    /// of the 13 raw observations as little-endian float64 bytes, the result
    /// N rows of 2 commands in [0, 1], the same way.
    fn act_as<'py>(
        &self,
        py: Python<'py>,
        role: &str,
        obs: &[u8],
    ) -> PyResult<Bound<'py, PyBytes>> {
        let role = match role {
            "evader" => Role::Evader,
            "interceptor" => Role::Interceptor,
            other => {
                return Err(PyValueError::new_err(format!(
                    "role must be 'evader' or 'interceptor', not {other:?}"
                )))
            }
        };
        let row = OBS_SIZE * 8;
        if !obs.len().is_multiple_of(row) {
            return Err(PyValueError::new_err(format!(
                "observations are {} bytes, not a whole number of {OBS_SIZE}-value float64 rows",
                obs.len()
            )));
        }
        let mut out = Vec::with_capacity(obs.len() / row * ACTION_SIZE * 8);
        let mut values = [0.0f64; OBS_SIZE];
        for chunk in obs.chunks_exact(row) {
            for (v, b) in values.iter_mut().zip(chunk.chunks_exact(8)) {
                *v = f64::from_le_bytes(b.try_into().expect("8-byte chunk"));
            }
            for a in self.inner.act_as(role, &values) {
                out.extend_from_slice(&a.to_le_bytes());
            }
        }
        Ok(PyBytes::new(py, &out))
    }
}

/// `n >= 2` points of the cubic Bezier curve from (A, v_A) to (D, v_D)
/// flown in time `t`, at evenly spaced tau from 0 to 1 (`uavsim::bezier`).
#[pyfunction]
pub fn bezier_curve(
    a: (f64, f64),
    va: (f64, f64),
    d: (f64, f64),
    vd: (f64, f64),
    t: f64,
    n: usize,
) -> PyResult<Vec<(f64, f64)>> {
    if n < 2 {
        return Err(PyValueError::new_err("n must be at least 2"));
    }
    let v = |p: (f64, f64)| Vector2::new(p.0, p.1);
    let (a, va, d, vd) = (v(a), v(va), v(d), v(vd));
    Ok((0..n)
        .map(|k| {
            let p = uavsim::bezier::curve_point(&a, &va, &d, &vd, t, k as f64 / (n - 1) as f64);
            (p[0], p[1])
        })
        .collect())
}
