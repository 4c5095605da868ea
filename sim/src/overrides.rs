//! Settings by dotted path: [`SimConfig::with_overrides`] applies the
//! `path = value` overrides a session is created with (the server's
//! `settings` map) to a configuration and validates the result.
//!
//! Its own module so that `config` (the types) and `validate` (the rules)
//! depend on neither it nor each other's callers.

use crate::config::SimConfig;
use crate::error::ConfigError;

impl SimConfig {
    /// Applies `dotted.path = value` overrides and validates the result.
    ///
    /// A value is parsed as JSON; one that is not valid JSON is taken as a
    /// JSON string (so `terminal_bonus.kind = velocity_match` works). A range
    /// can be set whole (`{"min":1,"max":2}`) or by end (`spawn.x.min`).
    pub fn with_overrides<'a, I>(&self, overrides: I) -> Result<SimConfig, ConfigError>
    where
        I: IntoIterator<Item = (&'a str, &'a str)>,
    {
        let mut tree =
            serde_json::to_value(self).map_err(|e| ConfigError::new("", e.to_string()))?;
        for (path, raw) in overrides {
            let value: serde_json::Value = serde_json::from_str(raw)
                .unwrap_or_else(|_| serde_json::Value::String(raw.to_string()));
            let mut node = &mut tree;
            if path.is_empty() {
                return Err(ConfigError::new(path, "empty setting path"));
            }
            for key in path.split('.') {
                node = node
                    .get_mut(key)
                    .ok_or_else(|| ConfigError::new(path, "no such setting"))?;
            }
            if node.is_object() && !value.is_object() {
                return Err(ConfigError::new(
                    path,
                    "is a group of settings; set one of its fields",
                ));
            }
            *node = value;
            // Deserialise after each override so the error names this path.
            serde_json::from_value::<SimConfig>(tree.clone())
                .map_err(|e| ConfigError::new(path, format!("bad value {raw:?}: {e}")))?;
        }
        let cfg: SimConfig =
            serde_json::from_value(tree).map_err(|e| ConfigError::new("", e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }
}
