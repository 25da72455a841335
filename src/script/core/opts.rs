//! Options maps: unknown keys are an error that names the accepted ones, and
//! typed getters turn a wrong type into a clear error.

use super::convert::{array_of, count, int, matrix, num, vector};
use super::{err, RResult};
use crate::math::{Matrix, Vector};
use rhai::{Dynamic, Map};

/// A checked options map: unknown keys are an error that names the accepted
/// ones; typed getters turn a wrong type into a clear error.
pub struct Opts {
    map: Map,
    func: String,
}

impl Opts {
    /// Check `map` against the keys `func` accepts.
    pub fn new(map: &Map, func: &str, allowed: &[&str]) -> RResult<Self> {
        let mut unknown: Vec<&str> = map
            .keys()
            .map(|k| k.as_str())
            .filter(|k| !allowed.contains(k))
            .collect();
        if !unknown.is_empty() {
            unknown.sort();
            return Err(err(format!(
                "{func}: unknown option{} {}; accepted options are: {}",
                if unknown.len() > 1 { "s" } else { "" },
                unknown.join(", "),
                allowed.join(", ")
            )));
        }
        Ok(Opts {
            map: map.clone(),
            func: func.to_string(),
        })
    }

    /// An empty options map (for the overload without options).
    pub fn empty(func: &str) -> Self {
        Opts {
            map: Map::new(),
            func: func.to_string(),
        }
    }

    /// The name of the function whose options these are.
    pub fn func(&self) -> &str {
        &self.func
    }

    fn what(&self, key: &str) -> String {
        format!("{}: option `{key}`", self.func)
    }

    /// The raw value of `key`, if present (unit `()` counts as absent).
    pub fn get(&self, key: &str) -> Option<&Dynamic> {
        self.map.get(key).filter(|d| !d.is_unit())
    }

    /// True when `key` was given.
    pub fn has(&self, key: &str) -> bool {
        self.get(key).is_some()
    }

    /// A number, or `default`.
    pub fn f64(&self, key: &str, default: f64) -> RResult<f64> {
        Ok(self.f64_opt(key)?.unwrap_or(default))
    }

    /// A number, if given.
    pub fn f64_opt(&self, key: &str) -> RResult<Option<f64>> {
        self.get(key).map(|d| num(d, &self.what(key))).transpose()
    }

    /// A positive finite number, or `default`.
    pub fn positive(&self, key: &str, default: f64) -> RResult<f64> {
        let x = self.f64(key, default)?;
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(err(format!(
                "{} must be a positive number, got {x}",
                self.what(key)
            )))
        }
    }

    /// A count, or `default`.
    pub fn usize(&self, key: &str, default: usize) -> RResult<usize> {
        Ok(self.usize_opt(key)?.unwrap_or(default))
    }

    /// A count, if given.
    pub fn usize_opt(&self, key: &str) -> RResult<Option<usize>> {
        self.get(key).map(|d| count(d, &self.what(key))).transpose()
    }

    /// A seed, if given.
    pub fn seed_opt(&self, key: &str) -> RResult<Option<u64>> {
        self.get(key)
            .map(|d| int(d, &self.what(key)).map(|i| i as u64))
            .transpose()
    }

    /// A boolean, or `default`.
    pub fn bool(&self, key: &str, default: bool) -> RResult<bool> {
        match self.get(key) {
            None => Ok(default),
            Some(d) => d
                .as_bool()
                .map_err(|t| err(format!("{} must be true or false, got {t}", self.what(key)))),
        }
    }

    /// A string, if given.
    pub fn string_opt(&self, key: &str) -> RResult<Option<String>> {
        self.get(key)
            .map(|d| {
                d.clone()
                    .into_string()
                    .map_err(|t| err(format!("{} must be a string, got {t}", self.what(key))))
            })
            .transpose()
    }

    /// One of `choices`, or `default`.
    pub fn choice(&self, key: &str, choices: &[&str], default: &str) -> RResult<String> {
        let s = self.string_opt(key)?.unwrap_or_else(|| default.to_string());
        if choices.contains(&s.as_str()) {
            Ok(s)
        } else {
            Err(err(format!(
                "{} must be one of {}, got \"{s}\"",
                self.what(key),
                choices
                    .iter()
                    .map(|c| format!("\"{c}\""))
                    .collect::<Vec<_>>()
                    .join(", ")
            )))
        }
    }

    /// A vector, if given.
    pub fn vector_opt(&self, key: &str) -> RResult<Option<Vector>> {
        self.get(key)
            .map(|d| vector(d, &self.what(key)))
            .transpose()
    }

    /// A matrix, if given.
    pub fn matrix_opt(&self, key: &str) -> RResult<Option<Matrix>> {
        self.get(key)
            .map(|d| matrix(d, &self.what(key)))
            .transpose()
    }

    /// An array of numbers (as `Vec<f64>`), if given.
    pub fn floats_opt(&self, key: &str) -> RResult<Option<Vec<f64>>> {
        Ok(self.vector_opt(key)?.map(|v| v.as_slice().to_vec()))
    }

    /// A list of strings (a single string counts as a list of one), if given.
    pub fn strings_opt(&self, key: &str) -> RResult<Option<Vec<String>>> {
        let Some(d) = self.get(key) else {
            return Ok(None);
        };
        if let Ok(s) = d.clone().into_string() {
            return Ok(Some(vec![s]));
        }
        array_of::<rhai::ImmutableString>(d, &self.what(key), "string")
            .map(|v| Some(v.into_iter().map(|s| s.to_string()).collect()))
    }
}
