//! Registration: [`Registrar`] registers a native function together with its
//! line in `modpol doc`, and [`Saveables`] are the types `save`/`load` know.

use super::docs::{DocEntry, Docs, OptionDoc};
use super::env::ScriptEnv;
use rhai::{Dynamic, Engine, RhaiNativeFunc, Variant};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::collections::BTreeMap;

type ToJson = Box<dyn Fn(&Dynamic) -> Option<serde_json::Value> + Send + Sync>;
type FromJson = Box<dyn Fn(serde_json::Value) -> Result<Dynamic, String> + Send + Sync>;

/// The types `save` and `load` know, by type tag.
#[derive(Default)]
pub struct Saveables {
    kinds: BTreeMap<String, (ToJson, FromJson)>,
}

impl Saveables {
    /// The tag and JSON of a value, if its type is saveable.
    pub fn to_json(&self, d: &Dynamic) -> Option<(String, serde_json::Value)> {
        self.kinds
            .iter()
            .find_map(|(tag, (to, _))| to(d).map(|v| (tag.clone(), v)))
    }

    /// Rebuild a value from its tag and JSON.
    pub fn from_json(&self, tag: &str, v: serde_json::Value) -> Result<Dynamic, String> {
        match self.kinds.get(tag) {
            Some((_, from)) => from(v),
            None => Err(format!(
                "unknown object type \"{}\" (known: {})",
                crate::error::excerpt(tag),
                self.kinds.keys().cloned().collect::<Vec<_>>().join(", ")
            )),
        }
    }

    /// The known tags.
    pub fn tags(&self) -> Vec<String> {
        self.kinds.keys().cloned().collect()
    }
}

// ------------------------------------------------------------ registrar ----

/// What each domain's `register` function receives: the engine, the docs, the
/// saveable types and the shared environment, with the current domain name.
pub struct Registrar<'a> {
    /// The engine being configured (for getters, operators and anything the
    /// helpers below do not cover; document those with [`Registrar::doc`]).
    pub engine: &'a mut Engine,
    docs: &'a mut Docs,
    saveables: &'a mut Saveables,
    env: ScriptEnv,
    domain: String,
}

impl<'a> Registrar<'a> {
    /// A registrar over the given parts.
    pub fn new(
        engine: &'a mut Engine,
        docs: &'a mut Docs,
        saveables: &'a mut Saveables,
        env: ScriptEnv,
    ) -> Self {
        Registrar {
            engine,
            docs,
            saveables,
            env,
            domain: "general".into(),
        }
    }

    /// Set the domain that following registrations are grouped under in `modpol doc`.
    pub fn domain(&mut self, name: &str) -> &mut Self {
        self.domain = name.to_string();
        self
    }

    /// The shared environment (seeded generator, current AST).
    pub fn env(&self) -> ScriptEnv {
        self.env.clone()
    }

    /// Register a native function with its signature and one line of help.
    /// The body should return `RResult` and run inside [`guard`].
    pub fn func<A: 'static, const N: usize, const X: bool, R: Variant + Clone, const F: bool>(
        &mut self,
        name: &str,
        signature: &str,
        help: &str,
        f: impl RhaiNativeFunc<A, N, X, R, F> + Send + Sync + 'static,
    ) -> &mut Self {
        self.engine.register_fn(name, f);
        self.doc(name, signature, help)
    }

    /// Add a documentation entry for something registered directly on the engine
    /// (a getter, an operator, an indexer).
    pub fn doc(&mut self, name: &str, signature: &str, help: &str) -> &mut Self {
        self.docs.entries.push(DocEntry {
            domain: self.domain.clone(),
            name: name.to_string(),
            signature: signature.to_string(),
            help: help.to_string(),
            options: Vec::new(),
        });
        self
    }

    /// Attach the table of options (key, default, doc line) to the entry
    /// added last, so that `modpol doc` lists them under it.
    pub fn with_options(&mut self, options: Vec<OptionDoc>) -> &mut Self {
        if let Some(e) = self.docs.entries.last_mut() {
            e.options = options;
        }
        self
    }

    /// Register a custom type under its script name.
    pub fn ty<T: Variant + Clone>(&mut self, name: &str) -> &mut Self {
        self.engine.register_type_with_name::<T>(name);
        self
    }

    /// Make a type saveable by `save`/`load` under `tag` (its JSON carries the tag
    /// and a format version).
    pub fn saveable<T: Variant + Clone + Serialize + DeserializeOwned>(
        &mut self,
        tag: &str,
    ) -> &mut Self {
        self.saveable_checked::<T>(tag, |_| Ok(()))
    }

    /// [`Registrar::saveable`] for a type whose parts must agree: `load`
    /// passes what it read through `validate` (the checks of the type's
    /// constructor), so it never builds a value the constructor would refuse.
    pub fn saveable_checked<T: Variant + Clone + Serialize + DeserializeOwned>(
        &mut self,
        tag: &str,
        validate: fn(&T) -> crate::Result<()>,
    ) -> &mut Self {
        let to: ToJson = Box::new(|d: &Dynamic| {
            d.read_lock::<T>()
                .and_then(|v| serde_json::to_value(&*v).ok())
        });
        let from: FromJson = Box::new(move |v: serde_json::Value| {
            // serde's message may quote the file's text: cut to a bound.
            let value = serde_json::from_value::<T>(v).map_err(|e| {
                crate::error::bounded(&e.to_string(), crate::error::PARSER_MESSAGE_CHARS)
            })?;
            validate(&value).map_err(|e| format!("the file's parts do not agree: {e}"))?;
            Ok(Dynamic::from(value))
        });
        self.saveables.kinds.insert(tag.to_string(), (to, from));
        self
    }
}
