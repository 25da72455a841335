//! Outcomes as script values: a rollout's outcome as a map (`reward`, each
//! reward term and note at the top level, e.g. `o.min_distance`,
//! `o.direction`, and `terms`, `paths` (Matrix values, rows = time steps) and
//! `notes` as maps), the map read back (`render`/`animate` take it), and the
//! outcome a script task's reward closure returns (a number, or
//! `#{ reward, terms, notes }`). Hockey outcomes also carry `control_final`,
//! the control puck's resting place [x, y].

use super::super::core::{err, matrix, num, type_name, RResult};
use crate::task::Outcome;
use rhai::{Dynamic, Map};

/// An outcome as a script map (see the module docs).
pub fn outcome_to_map(o: &Outcome) -> Map {
    let mut m = Map::new();
    m.insert("reward".into(), Dynamic::from_float(o.reward));
    let mut terms = Map::new();
    for (k, v) in &o.terms {
        terms.insert(k.as_str().into(), Dynamic::from_float(*v));
        m.insert(k.as_str().into(), Dynamic::from_float(*v));
    }
    let mut notes = Map::new();
    for (k, v) in &o.notes {
        notes.insert(k.as_str().into(), Dynamic::from(v.clone()));
        m.insert(k.as_str().into(), Dynamic::from(v.clone()));
    }
    let mut paths = Map::new();
    for (k, v) in &o.paths {
        paths.insert(k.as_str().into(), Dynamic::from(v.clone()));
    }
    // Hockey: where the control puck came to rest, as [x, y].
    if let Some(p) = o
        .path("control_puck")
        .filter(|p| p.nrows() > 0 && p.ncols() >= 3)
    {
        let last = p.nrows() - 1;
        let xy: rhai::Array = vec![
            Dynamic::from_float(p[(last, 1)]),
            Dynamic::from_float(p[(last, 2)]),
        ];
        m.insert("control_final".into(), xy.into());
    }
    m.insert("terms".into(), terms.into());
    m.insert("notes".into(), notes.into());
    m.insert("paths".into(), paths.into());
    m
}

/// Rebuild an outcome from the map [`outcome_to_map`] made.
pub fn outcome_from_map(m: &Map, what: &str) -> RResult<Outcome> {
    let sub = |key: &str| -> RResult<Map> {
        match m.get(key) {
            Some(d) => d.clone().try_cast::<Map>().ok_or_else(|| {
                err(format!("{what}: the outcome's `{key}` must be a map"))
            }),
            None => Err(err(format!(
                "{what}: expected an outcome map from a task's rollout (with `{key}`), got a map without it"
            ))),
        }
    };
    let reward = match m.get("reward") {
        Some(d) => num(d, &format!("{what}: outcome.reward"))?,
        None => 0.0,
    };
    let mut o = Outcome::from_reward(reward);
    for (k, v) in sub("terms")? {
        o.terms
            .push((k.to_string(), num(&v, &format!("{what}: term {k}"))?));
    }
    for (k, v) in sub("notes")? {
        o.notes.push((k.to_string(), v.to_string()));
    }
    for (k, v) in sub("paths")? {
        let mat = matrix(&v, &format!("{what}: path {k}"))?;
        o.paths.push((k.to_string(), mat));
    }
    Ok(o)
}

/// The outcome a reward closure returned: a number (the reward), or a map
/// `#{ reward, terms: #{ name: number }, notes: #{ name: string } }` whose
/// terms and notes the learning loop keeps in `run.history`.
pub fn outcome_of(d: Dynamic) -> crate::Result<Outcome> {
    // `key`: where in a returned map the number was (None: the result itself).
    let number = |d: &Dynamic, key: Option<&str>| -> crate::Result<f64> {
        let at = key.map(|k| format!(" for `{k}`")).unwrap_or_default();
        let r = if let Some(x) = d.clone().try_cast::<f64>() {
            x
        } else if let Some(i) = d.clone().try_cast::<i64>() {
            i as f64
        } else {
            return Err(crate::Error::invalid(format!(
                "the reward closure returned a {} ({d}){at}, expected a number",
                type_name(d)
            )));
        };
        if r.is_finite() {
            Ok(r)
        } else {
            Err(crate::Error::invalid(format!(
                "the reward closure returned {r}{at}, expected a finite number"
            )))
        }
    };
    let Some(m) = d.clone().try_cast::<Map>() else {
        return Ok(Outcome::from_reward(number(&d, None)?));
    };
    for k in m.keys() {
        if !["reward", "terms", "notes"].contains(&k.as_str()) {
            return Err(crate::Error::invalid(format!(
                "the reward closure's map has the unknown key `{k}`; it may have reward, terms, notes"
            )));
        }
    }
    let reward = m.get("reward").ok_or_else(|| {
        crate::Error::invalid("the reward closure returned a map without `reward`")
    })?;
    let mut out = Outcome::from_reward(number(reward, Some("reward"))?);
    let sub = |key: &str| -> crate::Result<Option<Map>> {
        match m.get(key) {
            None => Ok(None),
            Some(v) => v.clone().try_cast::<Map>().map(Some).ok_or_else(|| {
                crate::Error::invalid(format!(
                    "the reward closure's `{key}` must be a map, got {}",
                    type_name(v)
                ))
            }),
        }
    };
    if let Some(terms) = sub("terms")? {
        for (k, v) in terms {
            let x = number(&v, Some(&format!("terms.{k}")))?;
            out.terms.push((k.to_string(), x));
        }
    }
    if let Some(notes) = sub("notes")? {
        for (k, v) in notes {
            out.notes.push((k.to_string(), v.to_string()));
        }
    }
    Ok(out)
}
