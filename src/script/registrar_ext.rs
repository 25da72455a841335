//! More of [`Registrar`]: the registrations that are not plain functions —
//! getters and setters, indexers, further overloads of an operator or a
//! function documented once, and a type's `to_string`/`to_debug` pair — each
//! with its `modpol doc` entry, so that nothing a script can call is missing
//! from the docs (tests/docs.rs compares the two).
//!
//! A getter's signature names it as a property (`c.mean`, no parentheses), an
//! operator's as an expression (`a + b`); tests/docs.rs reads that to tell a
//! documented property from a documented method of the same name.

use super::core::{RResult, Registrar};
use rhai::{RhaiNativeFunc, Variant, INT};

impl Registrar<'_> {
    /// Register the getter `x.name` (documented by `signature`, e.g.
    /// `c.mean -> array`, and one line of help).
    pub fn getter<T: Variant + Clone, V: Variant + Clone>(
        &mut self,
        name: &str,
        signature: &str,
        help: &str,
        get: impl Fn(&mut T) -> V + Send + Sync + 'static,
    ) -> &mut Self {
        self.engine.register_get(name, move |x: &mut T| get(x));
        self.doc(name, signature, help)
    }

    /// Register the getter and setter of the property `x.name`, documented once.
    pub fn property<T: Variant + Clone, V: Variant + Clone>(
        &mut self,
        name: &str,
        signature: &str,
        help: &str,
        get: impl Fn(&mut T) -> V + Send + Sync + 'static,
        set: impl Fn(&mut T, V) + Send + Sync + 'static,
    ) -> &mut Self {
        self.engine
            .register_get(name, move |x: &mut T| get(x))
            .register_set(name, move |x: &mut T, v: V| set(x, v));
        self.doc(name, signature, help)
    }

    /// Register the getters of several properties of one type with one entry
    /// (`names` as `modpol doc` lists them, e.g. "label x mean"): for a group
    /// of plain fields whose one line of help says what each is.
    pub fn getters<T: Variant + Clone>(
        &mut self,
        signature: &str,
        help: &str,
        add: impl FnOnce(&mut PropertyGroup<'_, '_, T>),
    ) -> &mut Self {
        let mut g = PropertyGroup {
            r: self,
            names: Vec::new(),
            _t: std::marker::PhantomData,
        };
        add(&mut g);
        let names = g.names.join(" ");
        self.doc(&names, signature, help)
    }

    /// Register the indexer `x[i]` (read) and `x[i] = v` (write) of a type.
    pub fn indexer<T: Variant + Clone, V: Variant + Clone, W: Variant + Clone>(
        &mut self,
        signature: &str,
        help: &str,
        get: impl Fn(&mut T, INT) -> RResult<V> + Send + Sync + 'static,
        set: impl Fn(&mut T, INT, W) -> RResult<()> + Send + Sync + 'static,
    ) -> &mut Self {
        self.engine
            .register_indexer_get(move |x: &mut T, i: INT| get(x, i))
            .register_indexer_set(move |x: &mut T, i: INT, v: W| set(x, i, v));
        self.doc("[]", signature, help)
    }

    /// Register one more overload of `name` — an operator such as `*` or a
    /// function — whose documentation entry (one for all its overloads) is
    /// added with [`Registrar::doc`] or [`Registrar::func`] next to it.
    pub fn overload<
        A: 'static,
        const N: usize,
        const X: bool,
        R: Variant + Clone,
        const F: bool,
    >(
        &mut self,
        name: &str,
        f: impl RhaiNativeFunc<A, N, X, R, F> + Send + Sync + 'static,
    ) -> &mut Self {
        self.engine.register_fn(name, f);
        self
    }

    /// Register how a value of type `T` prints: `to_string` (what `print` and
    /// string interpolation show) and `to_debug` (what `debug` shows), with
    /// one entry `Type: var.to_string(), var.to_debug()` (the script name of
    /// the type first, so that tests/docs.rs can check every type's pair) and
    /// one line of help.
    pub fn display<T: Variant + Clone>(
        &mut self,
        var: &str,
        help: &str,
        to_string: impl Fn(&mut T) -> String + Send + Sync + 'static,
        to_debug: impl Fn(&mut T) -> String + Send + Sync + 'static,
    ) -> &mut Self {
        self.engine
            .register_fn("to_string", move |x: &mut T| to_string(x))
            .register_fn("to_debug", move |x: &mut T| to_debug(x));
        let ty = self
            .engine
            .map_type_name(std::any::type_name::<T>())
            .to_string();
        self.doc(
            "to_string to_debug",
            &format!("{ty}: {var}.to_string(), {var}.to_debug()"),
            help,
        )
    }
}

/// The properties of one type registered by [`Registrar::getters`].
pub struct PropertyGroup<'r, 'a, T> {
    r: &'r mut Registrar<'a>,
    names: Vec<String>,
    _t: std::marker::PhantomData<T>,
}

impl<T: Variant + Clone> PropertyGroup<'_, '_, T> {
    /// Register the getter `x.name`.
    pub fn get<V: Variant + Clone>(
        &mut self,
        name: &str,
        get: impl Fn(&mut T) -> V + Send + Sync + 'static,
    ) -> &mut Self {
        self.r.engine.register_get(name, move |x: &mut T| get(x));
        self.names.push(name.to_string());
        self
    }

    /// Register the getter and setter of `x.name`.
    pub fn get_set<V: Variant + Clone>(
        &mut self,
        name: &str,
        get: impl Fn(&mut T) -> V + Send + Sync + 'static,
        set: impl Fn(&mut T, V) + Send + Sync + 'static,
    ) -> &mut Self {
        self.r
            .engine
            .register_get(name, move |x: &mut T| get(x))
            .register_set(name, move |x: &mut T, v: V| set(x, v));
        self.names.push(name.to_string());
        self
    }
}
