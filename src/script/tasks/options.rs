//! The simulated tasks' scene options, each declared once: one table row
//! gives the option's script key, the struct field it sets, how it is read
//! (positive number, any number, count, fixed-size list), and its doc line;
//! the default comes from the options struct's `Default`. The constructor's
//! accepted keys, its `modpol doc` signature and option lines, and the reading
//! of a script's options map are all made from the table, so a new option is
//! one row (and one field with its default).

use super::super::core::{err, OptionDoc, Opts, RResult};
use crate::task::hockey::HockeyOptions;
use crate::task::tetherball::TetherOptions;
use rhai::Map;

/// One scene option of the options struct `T`.
pub struct SceneOption<T: 'static> {
    /// The key scripts write (`friction`).
    pub key: &'static str,
    /// One line saying what it is, with its unit.
    pub doc: &'static str,
    /// Read the key (when given) into its field of `T`.
    read: fn(&Opts, &mut T) -> RResult<()>,
    /// The field's value as a script literal.
    show: fn(&T) -> String,
    /// A different valid value of the field, as a script literal (tests).
    #[cfg(test)]
    nudged: fn(&T) -> String,
}

/// A value an option can hold: how it prints as a script literal.
trait Literal: Sized {
    fn literal(&self) -> String;
    /// A different value of the same kind that is still valid to read.
    #[cfg(test)]
    fn nudged(&self) -> Self;
}

impl Literal for f64 {
    fn literal(&self) -> String {
        // `{:?}` keeps a decimal point (2.0, not 2), so the literal is a float.
        format!("{self:?}")
    }
    #[cfg(test)]
    fn nudged(&self) -> Self {
        self * 1.25 + 0.125
    }
}

impl Literal for usize {
    fn literal(&self) -> String {
        self.to_string()
    }
    #[cfg(test)]
    fn nudged(&self) -> Self {
        self + 1
    }
}

impl<const N: usize> Literal for [f64; N] {
    fn literal(&self) -> String {
        let parts: Vec<String> = self.iter().map(Literal::literal).collect();
        format!("[{}]", parts.join(", "))
    }
    #[cfg(test)]
    fn nudged(&self) -> Self {
        self.map(|x| x.nudged())
    }
}

impl Literal for (f64, f64) {
    fn literal(&self) -> String {
        [self.0, self.1].literal()
    }
    #[cfg(test)]
    fn nudged(&self) -> Self {
        (self.0.nudged(), self.1.nudged())
    }
}

/// The readers a table row names: each checks its kind of value.
mod read {
    use super::{err, Opts, RResult};

    /// A positive finite number.
    pub fn positive(o: &Opts, key: &str, current: f64) -> RResult<f64> {
        o.positive(key, current)
    }

    /// Any number (its range is checked by the struct's `validate`).
    pub fn float(o: &Opts, key: &str, current: f64) -> RResult<f64> {
        o.f64(key, current)
    }

    /// A count (a non-negative integer).
    pub fn count(o: &Opts, key: &str, current: usize) -> RResult<usize> {
        o.usize(key, current)
    }

    /// Exactly N numbers.
    pub fn numbers<const N: usize>(o: &Opts, key: &str, current: [f64; N]) -> RResult<[f64; N]> {
        match o.floats_opt(key)? {
            None => Ok(current),
            Some(v) => v.as_slice().try_into().map_err(|_| {
                err(format!(
                    "{}: option `{key}` must be a list of {N} numbers, got {}",
                    o.func(),
                    v.len()
                ))
            }),
        }
    }

    /// An interval [from, to].
    pub fn interval(o: &Opts, key: &str, current: (f64, f64)) -> RResult<(f64, f64)> {
        let [a, b] = numbers::<2>(o, key, [current.0, current.1])?;
        Ok((a, b))
    }
}

/// Declare a table of scene options: `key => field.path: reader, "doc";`.
macro_rules! scene_options {
    ($(#[$meta:meta])* const $name:ident: $T:ty {
        $($key:ident => $($field:ident).+ : $reader:ident, $doc:literal;)*
    }) => {
        $(#[$meta])*
        pub const $name: &[SceneOption<$T>] = &[$(SceneOption {
                key: stringify!($key),
                doc: $doc,
                read: |o, t| {
                    t.$($field).+ = read::$reader(o, stringify!($key), t.$($field).+)?;
                    Ok(())
                },
                show: |t| t.$($field).+.literal(),
                #[cfg(test)]
                nudged: |t| t.$($field).+.nudged().literal(),
            }),*];
    };
}

scene_options! {
    /// The options of both hockey tasks: the physics scene, the strike and the arm.
    const HOCKEY: HockeyOptions {
        dt => scene.dt: positive, "simulation time step (s)";
        friction => scene.friction: positive, "Coulomb friction μ of the pucks on the field (a free puck slows at μg)";
        restitution => scene.restitution: float, "restitution e of puck–puck contacts";
        puck_radius => scene.puck_radius: positive, "puck radius (m)";
        puck_height => scene.puck_height: positive, "puck height (m)";
        control_mass => scene.control_mass: positive, "mass of the control puck (kg)";
        target_mass => scene.target_mass: positive, "mass of the target puck (kg)";
        gravity => scene.gravity: positive, "gravity g (m/s²)";
        rest_speed => scene.rest_speed: positive, "a puck slower than this rests (m/s)";
        rest_steps => scene.rest_steps: count, "both pucks rest this many steps: the strike ends";
        max_time => scene.max_time: positive, "hard time limit of one strike (s)";
        field_half => scene.field_half: positive, "half the side of the square field, centred on the robot base (m)";
        solver_iterations => scene.solver_iterations: count, "rapier solver iterations per step";
        stick_substeps => scene.stick_substeps: count, "physics steps per time step while the stick moves";
        strike_duration => strike_duration: positive, "duration T of the demonstrated strike (s)";
        stick_restitution => stick_restitution: float, "restitution of the stick's blade";
        basis => basis: count, "DMP basis functions per joint";
        brake_time => brake_time: float, "time over which the arm decelerates after a moving end (s)";
    }
}

scene_options! {
    /// The sequential game's zones (in addition to [`HOCKEY`]).
    const ZONES: HockeyOptions {
        zones => zones: numbers, "inner radii of zones 1, 2, 3 from the robot base (m)";
        zone_depth => zone_depth: float, "radial depth of each zone (m)";
        zone_sector => zone_sector: interval, "angular sector of the zones about the base, [from, to] (rad)";
    }
}

scene_options! {
    /// The tetherball options: the string, ball and pole, and the two strokes.
    const TETHERBALL: TetherOptions {
        dt => scene.dt: positive, "simulation time step (s)";
        duration => scene.duration: positive, "longest simulated time if the ball is never hit (s)";
        window => scene.window: positive, "how long after the first hit the winding speed is measured (s)";
        pole_radius => scene.pole_radius: positive, "pole radius (m)";
        pole_height => scene.pole_height: positive, "height of the pole's top above the floor (m)";
        ceiling => scene.ceiling: positive, "height of the ceiling above the floor (m)";
        anchor_gap => scene.anchor_gap: float, "gap between the pole's surface and the string's anchor (m)";
        string_length => scene.string_length: positive, "length of the string (m)";
        segments => scene.segments: count, "number of links of the string";
        string_mass => scene.string_mass: positive, "total mass of the string (kg)";
        string_radius => scene.string_radius: positive, "radius of the string (its contact skin with pole, floor and ceiling, m)";
        ball_radius => scene.ball_radius: positive, "ball radius (m)";
        ball_mass => scene.ball_mass: positive, "ball mass (kg)";
        restitution => scene.restitution: float, "restitution of ball–racket contacts";
        damping => scene.damping: float, "air drag as linear damping on ball and string (1/s)";
        gravity => scene.gravity: positive, "gravity g (m/s²)";
        solver_iterations => scene.solver_iterations: count, "rapier solver iterations per step";
        swing_duration => swing_duration: positive, "duration of the demonstrated swing-in (s)";
        hit_duration => hit_duration: positive, "duration of the demonstrated hit (s)";
        sweep => sweep: positive, "half-amplitude of the hitting arc of joint j1 (rad)";
        basis => basis: count, "DMP basis functions per joint";
    }
}

/// Read the options map `m` of `func` over `defaults` (the task's own
/// defaults) through the rows of `tables`; a key no row has is an error that names the accepted ones.
pub fn read_options<T>(
    m: &Map,
    func: &str,
    tables: &[&[SceneOption<T>]],
    defaults: T,
) -> RResult<T> {
    let keys: Vec<&str> = tables
        .iter()
        .flat_map(|t| t.iter().map(|o| o.key))
        .collect();
    let o = Opts::new(m, func, &keys)?;
    let mut out = defaults;
    for row in tables.iter().flat_map(|t| t.iter()) {
        (row.read)(&o, &mut out)?;
    }
    Ok(out)
}

/// The rows of `tables` as `modpol doc` lists them, with the values of `d`
/// (the task's defaults).
pub fn option_docs<T>(tables: &[&[SceneOption<T>]], d: &T) -> Vec<OptionDoc> {
    tables
        .iter()
        .flat_map(|t| t.iter())
        .map(|row| OptionDoc {
            key: row.key.to_string(),
            default: (row.show)(d),
            doc: row.doc.to_string(),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rhai::{Dynamic, Engine};

    fn value(literal: &str) -> Dynamic {
        Engine::new().eval_expression::<Dynamic>(literal).unwrap()
    }

    /// Every row is wired to a field of its own: giving the default back
    /// leaves the options at their defaults, and a nudged value moves them.
    fn rows_set_their_fields<T: Default + PartialEq + std::fmt::Debug>(
        func: &str,
        tables: &[&[SceneOption<T>]],
    ) {
        let d = T::default();
        let mut keys = Vec::new();
        for row in tables.iter().flat_map(|t| t.iter()) {
            assert!(!keys.contains(&row.key), "{func}: key {} twice", row.key);
            keys.push(row.key);
            let same: Map = [(row.key.into(), value(&(row.show)(&d)))]
                .into_iter()
                .collect();
            assert_eq!(
                read_options(&same, func, tables, T::default()).unwrap(),
                d,
                "{}",
                row.key
            );
            let moved: Map = [(row.key.into(), value(&(row.nudged)(&d)))]
                .into_iter()
                .collect();
            let got = read_options(&moved, func, tables, T::default()).unwrap();
            assert_ne!(got, d, "{func}: `{}` set no field", row.key);
            assert_eq!((row.show)(&got), (row.nudged)(&d), "{}", row.key);
        }
    }

    #[test]
    fn every_option_sets_its_field() {
        rows_set_their_fields("hockey_target", &[HOCKEY]);
        rows_set_their_fields("hockey_sequential", &[HOCKEY, ZONES]);
        rows_set_their_fields("tetherball", &[TETHERBALL]);
    }

    #[test]
    fn unknown_keys_and_wrong_shapes_are_errors_that_say_what_is_expected() {
        let m: Map = [("frcition".into(), Dynamic::from_float(0.1))]
            .into_iter()
            .collect();
        let e = read_options(&m, "hockey_target", &[HOCKEY], HockeyOptions::default())
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("unknown option frcition") && e.contains("friction"),
            "{e}"
        );
        let m: Map = [("zones".into(), value("[2.0, 3.0]"))]
            .into_iter()
            .collect();
        let e = read_options(
            &m,
            "hockey_sequential",
            &[HOCKEY, ZONES],
            HockeyOptions::sequential(),
        )
        .err()
        .unwrap()
        .to_string();
        assert!(
            e.contains("`zones` must be a list of 3 numbers, got 2"),
            "{e}"
        );
        let m: Map = [("dt".into(), value("-0.01"))].into_iter().collect();
        let e = read_options(&m, "tetherball", &[TETHERBALL], TetherOptions::default())
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("`dt` must be a positive number"), "{e}");
    }

    #[test]
    fn the_docs_list_every_row_and_floats_stay_floats() {
        let docs = option_docs(&[HOCKEY, ZONES], &HockeyOptions::sequential());
        let keys: Vec<&str> = docs.iter().map(|o| o.key.as_str()).collect();
        let rows: Vec<&str> = HOCKEY.iter().chain(ZONES.iter()).map(|r| r.key).collect();
        assert_eq!(keys, rows);
        // 2.0 shows as "2.0": the literal is a Rhai float, as the field is.
        assert_eq!(2.0f64.literal(), "2.0");
        assert_eq!([2.5, 3.0].literal(), "[2.5, 3.0]");
        assert!(value(&2.0f64.literal()).is_float());
    }
}
