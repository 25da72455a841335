//! The registry that reads saved policies back: a type tag per policy kind and
//! the function that rebuilds it from its JSON. [`TaggedPolicy`] is the
//! serialised form of any `Box<dyn Policy>` (in checkpoints, saved runs and
//! script `save`). A registry is a plain value passed to whoever decodes (the
//! learning loop takes it in its options, a `Runtime` keeps its own), not
//! process-wide state: two runtimes in one program can know different kinds.

use super::Policy;
use crate::error::{Error, Result};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A policy in serialised form: its kind's tag and its own JSON.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaggedPolicy {
    /// The tag its kind was registered under ([`Policy::kind`]).
    pub kind: String,
    /// What [`Policy::to_json`] wrote.
    pub data: serde_json::Value,
}

impl TaggedPolicy {
    /// The serialised form of `p`.
    pub fn of(p: &dyn Policy) -> Result<Self> {
        Ok(TaggedPolicy {
            kind: p.kind().to_string(),
            data: p.to_json()?,
        })
    }
}

/// Rebuilds one kind of policy from its JSON (validating it as its
/// constructor does).
pub type PolicyDecoder = fn(serde_json::Value) -> Result<Box<dyn Policy>>;

fn decode_as<T: Policy + DeserializeOwned>(v: serde_json::Value) -> Result<Box<dyn Policy>> {
    serde_json::from_value::<T>(v)
        .map(|p| Box::new(p) as Box<dyn Policy>)
        .map_err(|e| {
            Error::invalid(format!(
                "the saved policy is malformed: {}",
                crate::error::bounded(&e.to_string(), crate::error::PARSER_MESSAGE_CHARS)
            ))
        })
}

/// The policy kinds a program can read back, by tag.
#[derive(Clone, Debug, Default)]
pub struct PolicyKinds {
    decoders: BTreeMap<String, PolicyDecoder>,
}

impl PolicyKinds {
    /// A registry that knows no kind yet (see `learn::policy_kinds` for the
    /// built-in ones).
    pub fn empty() -> Self {
        Self::default()
    }

    /// Know the kind `T` under `tag` (which must be what `T::kind` returns).
    /// Registering a tag again replaces its decoder.
    pub fn register<T: Policy + DeserializeOwned>(&mut self, tag: &str) -> &mut Self {
        self.decoders.insert(tag.to_string(), decode_as::<T>);
        self
    }

    /// The same registry with `T` added (builder form of [`PolicyKinds::register`]).
    pub fn with<T: Policy + DeserializeOwned>(mut self, tag: &str) -> Self {
        self.register::<T>(tag);
        self
    }

    /// Rebuild a policy from its serialised form.
    pub fn decode(&self, t: &TaggedPolicy) -> Result<Box<dyn Policy>> {
        let f = self.decoders.get(&t.kind).ok_or_else(|| {
            Error::invalid(format!(
                "unknown policy kind \"{}\" (known: {})",
                t.kind,
                self.tags().join(", ")
            ))
        })?;
        let p = f(t.data.clone())?;
        if p.kind() != t.kind {
            return Err(Error::invalid(format!(
                "the policy kind registered as \"{}\" reports itself as \"{}\"",
                t.kind,
                p.kind()
            )));
        }
        Ok(p)
    }

    /// The known tags, sorted.
    pub fn tags(&self) -> Vec<String> {
        self.decoders.keys().cloned().collect()
    }

    /// True when `tag` is known.
    pub fn knows(&self, tag: &str) -> bool {
        self.decoders.contains_key(tag)
    }
}
