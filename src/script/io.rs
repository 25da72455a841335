//! Seeds and random numbers (`seed`, `rand`, `randn`) and `save` / `load` for
//! every saveable modpol object.

use super::core::{err, guard, int, RResult, Registrar, Saveables};
use crate::sandbox::Access;
use rand::Rng as _;
use rand_distr::StandardNormal;
use rhai::{Dynamic, ImmutableString};
use std::sync::{Arc, RwLock};

/// Register `seed`, `rand`, `randn`.
pub fn register(r: &mut Registrar) {
    r.domain("randomness");
    let env = r.env();
    r.func(
        "seed",
        "seed(n)",
        "re-seed the runtime's ChaCha generator (overrides --seed)",
        move |n: Dynamic| -> RResult<()> {
            guard(|| {
                env.reseed(int(&n, "seed")? as u64);
                Ok(())
            })
        },
    );
    let env = r.env();
    r.func(
        "rand",
        "rand() -> float",
        "a uniform draw in [0, 1) from the runtime generator",
        move || -> f64 { env.with_rng(|g| g.random::<f64>()) },
    );
    let env = r.env();
    r.func(
        "randn",
        "randn() -> float",
        "a standard normal draw from the runtime generator",
        move || -> f64 { env.with_rng(|g| g.sample(StandardNormal)) },
    );
}

/// Register `save` and `load` over the finished registry of saveable types.
pub fn register_save_load(r: &mut Registrar, kinds: Arc<RwLock<Saveables>>) {
    r.domain("files");
    let k = kinds.clone();
    let env = r.env();
    r.func(
        "save",
        "save(value, path)",
        "write a modpol object as JSON with a type tag and format version (atomic)",
        move |v: Dynamic, path: ImmutableString| -> RResult<()> {
            guard(|| {
                let file = env.gate("save", &path, Access::Write)?;
                let k = k.read().unwrap_or_else(|p| p.into_inner());
                let (tag, data) = k.to_json(&v).ok_or_else(|| {
                    err(format!(
                        "save: cannot save a value of type {}; saveable types are: {}",
                        super::core::type_name(&v),
                        k.tags().join(", ")
                    ))
                })?;
                // JSON has no NaN or ∞ (serde writes null), so a value holding
                // one would be written and then refused by load: the value is
                // read back before it is written, and refused if it does not.
                if let Err(e) = k.from_json(&tag, data.clone()) {
                    let why = if e.contains("null") {
                        "; JSON cannot hold NaN or infinite numbers, so replace them (or save the finite parts) first"
                    } else {
                        ""
                    };
                    return Err(err(format!("save: this {tag} would not load back ({e}){why}")));
                }
                crate::io::save_envelope(&file, &tag, data)?;
                Ok(())
            })
        },
    );
    let env = r.env();
    r.func(
        "load",
        "load(path) -> object",
        "read an object written by save()",
        move |path: ImmutableString| -> RResult<Dynamic> {
            guard(|| {
                let file = env.gate("load", &path, Access::Read)?;
                let saved = crate::io::load_envelope(&file)?;
                kinds
                    .read()
                    .unwrap_or_else(|p| p.into_inner())
                    .from_json(&saved.tag, saved.data)
                    .map_err(|e| err(format!("load: {path}: {e}")))
            })
        },
    );
}
