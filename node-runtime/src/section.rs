//! Reading a node's scenario section: TOML into the model's section type with every error
//! naming its field (`soil.geometry.x_max`), and the checks of physical values the models share.
//!
//! A node gets its section as TOML text (`Setup::section`), parses it here and checks it with
//! the model's own rules before it builds anything, in `Check` and in `Setup` alike: the run
//! refuses what `orchestrator check` refuses.

use std::fmt::Display;

use serde::de::DeserializeOwned;

use crate::SolverError;

/// Parse `text`, the `[prefix]` section of the scenario. A TOML or type error names the field it
/// concerns, `prefix.<table>.<key>`.
pub fn parse<T: DeserializeOwned>(prefix: &str, text: &str) -> Result<T, SolverError> {
    toml::from_str(text).map_err(|e| {
        let message = e.message().trim_end().to_string();
        let mut inner = e.span().map(|s| field_at(text, s.start)).unwrap_or_default();
        // An unknown key's error spans its whole table: name the key itself.
        if let Some(key) = message.strip_prefix("unknown field `").and_then(|m| m.split('`').next()) {
            let parts: Vec<&str> = inner.split('.').filter(|p| !p.is_empty()).collect();
            inner = match parts.iter().position(|p| *p == key) {
                Some(i) => parts[..=i].join("."),
                None if inner.is_empty() => key.to_string(),
                None => format!("{inner}.{key}"),
            };
        }
        let field = if inner.is_empty() { prefix.to_string() } else { format!("{prefix}.{inner}") };
        SolverError::config(field, message)
    })
}

/// Complete the tables under `key` (such as `layers.<name>` or `materials.<zone>`) that the
/// section gives in part, key by key, from the defaults of the same name: one value of a table
/// can then be given, or swept, alone. Names without defaults are left as given (the model's
/// parser names what they miss). Returns the completed section text.
pub fn fill_named_tables(prefix: &str, text: &str, key: &str, defaults: &[(String, toml::Table)]) -> Result<String, SolverError> {
    let mut table: toml::Table = parse(prefix, text)?;
    // `key` empty: the named tables are the section's own.
    let named = if key.is_empty() { Some(&mut table) } else { table.get_mut(key).and_then(toml::Value::as_table_mut) };
    if let Some(named) = named {
        for (name, value) in named.iter_mut() {
            let (Some(given), Some((_, default))) = (value.as_table_mut(), defaults.iter().find(|(n, _)| n == name)) else { continue };
            for (k, v) in default {
                given.entry(k.clone()).or_insert_with(|| v.clone());
            }
        }
    }
    Ok(toml::to_string(&table).expect("a TOML table serialises"))
}

/// A serialisable value as a TOML table (for [`fill_named_tables`]' defaults).
pub fn as_table<T: serde::Serialize>(value: &T) -> toml::Table {
    toml::Table::try_from(value).expect("a struct serialises to a TOML table")
}

/// The dotted path of the key whose value starts at byte `offset` of a TOML text, for error
/// messages: the innermost `[table]` header above it plus the key on its line ("" at the top
/// level before any key).
pub fn field_at(text: &str, offset: usize) -> String {
    let offset = offset.min(text.len());
    // A span on a table header (`[a.b]`, or a name in it) is about that table.
    let line_start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let line = text[line_start..].lines().next().unwrap_or("").trim();
    if line.starts_with('[') && line.ends_with(']') {
        return line.trim_matches(|c| c == '[' || c == ']').trim().to_string();
    }
    let before = &text[..offset];
    let mut table = String::new();
    for line in before.lines() {
        let l = line.trim();
        if l.starts_with('[') && l.ends_with(']') {
            table = l.trim_matches(|c| c == '[' || c == ']').trim().to_string();
        }
    }
    let line = before.rsplit('\n').next().unwrap_or("");
    let key = line.split('=').next().unwrap_or("").trim().trim_matches('"');
    let key = if key.starts_with('[') || key.starts_with('#') { "" } else { key };
    match (table.is_empty(), key.is_empty()) {
        (true, true) => String::new(),
        (true, false) => key.to_string(),
        (false, true) => table,
        (false, false) => format!("{table}.{key}"),
    }
}

/// `v > 0` and finite.
pub fn positive(field: impl Display, v: f64) -> Result<(), SolverError> {
    if v > 0.0 && v.is_finite() { Ok(()) } else { Err(SolverError::config(field.to_string(), format!("must be a positive number, got {v}"))) }
}

/// `v >= 0` and finite.
pub fn non_negative(field: impl Display, v: f64) -> Result<(), SolverError> {
    if v >= 0.0 && v.is_finite() { Ok(()) } else { Err(SolverError::config(field.to_string(), format!("must be a number >= 0, got {v}"))) }
}

/// A finite number.
pub fn finite(field: impl Display, v: f64) -> Result<(), SolverError> {
    if v.is_finite() { Ok(()) } else { Err(SolverError::config(field.to_string(), format!("must be a finite number, got {v}"))) }
}

/// An isotropic elastic material: E > 0, density > 0, -1 < nu < 0.5 (positive definite
/// elasticity; nu = 0.5 is incompressible, which displacement elements cannot carry).
pub fn elastic_material(prefix: impl Display, youngs_modulus: f64, poisson: f64, density: f64) -> Result<(), SolverError> {
    positive(format!("{prefix}.youngs_modulus"), youngs_modulus)?;
    positive(format!("{prefix}.density"), density)?;
    if !(poisson > -1.0 && poisson < 0.5) {
        return Err(SolverError::config(format!("{prefix}.poisson"), format!("must lie in (-1, 0.5) (0.5 is incompressible), got {poisson}")));
    }
    Ok(())
}

/// `lo <= x <= hi` for a position `x`, m, that must lie within a model.
pub fn inside(field: impl Display, x: f64, lo: f64, hi: f64, model: &str) -> Result<(), SolverError> {
    if x.is_finite() && x >= lo - 1e-9 && x <= hi + 1e-9 {
        Ok(())
    } else {
        Err(SolverError::config(field.to_string(), format!("x = {x} m lies outside the {model} ({lo} to {hi} m)")))
    }
}

/// A count that must be at least 1 and at most `max` (a size guard against typos such as an
/// extra zero: the model's memory estimate refuses what does not fit, this refuses first what
/// no machine could hold).
pub fn count(field: impl Display, n: usize, max: usize) -> Result<(), SolverError> {
    if n == 0 {
        return Err(SolverError::config(field.to_string(), "must be at least 1"));
    }
    if n > max {
        return Err(SolverError::config(field.to_string(), format!("{n} is more than {max}")));
    }
    Ok(())
}

/// Resident memory of a node process before its model: code, libraries, the iceoryx2 ports
/// (9-12 MB measured for the four nodes on the quick and default scenarios). Every model's
/// memory estimate includes it.
pub const PROCESS_BYTES: u64 = 10_000_000;

/// The size guard: refuse a model whose estimated peak memory, `needed` bytes, is more than 90%
/// of what the machine has available now (`MemAvailable`), naming `field` and `what` it is.
pub fn fits_in_memory(field: &str, what: impl FnOnce() -> String, needed: f64, hint: Option<&str>) -> Result<(), SolverError> {
    let Some(available) = tttz_numerics::memory::available() else { return Ok(()) };
    if needed > 0.9 * available as f64 {
        return Err(SolverError::TooLarge { field: field.into(), what: what(), needed: needed.min(u64::MAX as f64) as u64, available, hint: hint.map(str::to_string) });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct S {
        a: f64,
        #[serde(default)]
        inner: Inner,
    }
    #[derive(Debug, Default, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Inner {
        #[serde(default)]
        b: f64,
    }

    #[test]
    fn errors_name_the_field() {
        let e = parse::<S>("soil", "a = \"x\"\n").unwrap_err();
        assert_eq!(e.field(), Some("soil.a"), "{e}");
        let e = parse::<S>("soil", "a = 1.0\n[inner]\nb = true\n").unwrap_err();
        assert_eq!(e.field(), Some("soil.inner.b"), "{e}");
        let e = parse::<S>("soil", "a = 1.0\n[inner]\nc = 1.0\n").unwrap_err();
        assert_eq!(e.field(), Some("soil.inner.c"), "{e}");
        let e = parse::<S>("soil", "a = 1.0\n\n[other.peat]\nb = 1.0\n").unwrap_err();
        assert_eq!(e.field(), Some("soil.other"), "{e}");
        let e = parse::<S>("vehicle", "a = 1.0\nsped = 2.0\n").unwrap_err();
        assert_eq!(e.field(), Some("vehicle.sped"), "{e}");
        assert!(parse::<S>("soil", "a = 1.0\n").is_ok());
    }

    #[test]
    fn materials_and_ranges() {
        assert!(elastic_material("m", 1e6, 0.3, 1800.0).is_ok());
        for (e, nu, rho, field) in [(-1e6, 0.3, 1800.0, "m.youngs_modulus"), (1e6, 0.5, 1800.0, "m.poisson"), (1e6, -1.0, 1800.0, "m.poisson"), (1e6, 0.3, 0.0, "m.density"), (f64::NAN, 0.3, 1.0, "m.youngs_modulus")] {
            assert_eq!(elastic_material("m", e, nu, rho).unwrap_err().field(), Some(field));
        }
        assert!(inside("x", 900.0, -4.0, 34.0, "soil model").unwrap_err().to_string().contains("outside the soil model"));
        assert!(count("n", 0, 10).is_err() && count("n", 11, 10).is_err() && count("n", 10, 10).is_ok());
    }
}
