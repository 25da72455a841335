//! Demonstration files: CSV with a header row, a `t` column for time, an
//! optional `demo` column that splits one file into several demonstrations,
//! and one column per degree of freedom. `load_demos` reads one file or every
//! file a glob pattern matches (sorted by path); `save_demos` writes the same
//! format, which `load_demos` reads back exactly. Errors name the file and
//! line and quote at most [`crate::error::EXCERPT_CHARS`] characters of it.

use super::trajectory::Trajectory;
use crate::error::excerpt;
use crate::error::{Error, Result};
use crate::math::Matrix;
use crate::sandbox::{Access, FileAccess};
use std::path::Path;

fn perr(file: &str, line: usize, msg: impl Into<String>) -> Error {
    Error::Parse {
        file: file.to_string(),
        line,
        msg: msg.into(),
    }
}

/// Read every demonstration from a CSV file or from all files a glob pattern
/// (`*`, `?`, `[..]`) matches, in sorted path order.
pub fn load_demos(path_or_glob: &str) -> Result<Vec<Trajectory>> {
    load_demos_within(path_or_glob, &FileAccess::Unrestricted)
}

/// [`load_demos`] through the file gate. A file is checked before it is
/// read; a pattern's folder (its part before the first wildcard) before it
/// is listed, and its matches are only those the gate lets through: a match
/// outside the readable folders (through `..` or a symlink) is left out
/// without a word, so the result tells nothing about files the script may
/// not read.
pub fn load_demos_within(path_or_glob: &str, access: &FileAccess) -> Result<Vec<Trajectory>> {
    let is_glob = path_or_glob.contains(['*', '?', '[']);
    // (the name as matched, for messages; the path to open)
    let files: Vec<(String, std::path::PathBuf)> = if is_glob {
        access.gate_glob("load_demos", path_or_glob)?;
        let mut v: Vec<(String, std::path::PathBuf)> = glob::glob(path_or_glob)
            .map_err(|e| Error::invalid(format!("bad file pattern \"{path_or_glob}\": {e}")))?
            .filter_map(|p| p.ok())
            .filter_map(|p| {
                let open = access.gate("load_demos", &p, Access::Read).ok()?;
                open.is_file().then(|| (p.display().to_string(), open))
            })
            .collect();
        v.sort();
        if v.is_empty() {
            return Err(Error::invalid(format!(
                "no demonstration files match \"{path_or_glob}\""
            )));
        }
        v
    } else {
        let open = access.gate("load_demos", Path::new(path_or_glob), Access::Read)?;
        vec![(path_or_glob.to_string(), open)]
    };
    let mut out = Vec::new();
    for (name, open) in files {
        let text = std::fs::read_to_string(&open).map_err(|e| Error::io(&name, e))?;
        out.extend(parse_demos(&text, &name)?);
    }
    Ok(out)
}

/// Parse CSV text (named `file` in error messages) into demonstrations.
pub fn parse_demos(text: &str, file: &str) -> Result<Vec<Trajectory>> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty());
    let (hline, header) = lines.next().ok_or_else(|| {
        perr(
            file,
            0,
            "the file is empty; expected a header row such as `t,q1,q2`",
        )
    })?;
    let names: Vec<&str> = header.split(',').map(|s| s.trim()).collect();
    // A repeated name (`t,t,q1`) would make the second `t` a joint.
    if let Some((i, n)) = names
        .iter()
        .enumerate()
        .find(|(i, n)| names[..*i].contains(n))
    {
        return Err(perr(
            file,
            hline,
            format!(
                "the header names column `{}` twice (column {} repeats an earlier one)",
                excerpt(n),
                i + 1
            ),
        ));
    }
    let t_col = names.iter().position(|n| *n == "t").ok_or_else(|| {
        perr(
            file,
            hline,
            format!(
                "the header has no `t` column (found: {})",
                excerpt(&names.join(", "))
            ),
        )
    })?;
    let demo_col = names.iter().position(|n| *n == "demo");
    let dof_cols: Vec<usize> = (0..names.len())
        .filter(|&c| c != t_col && Some(c) != demo_col)
        .collect();
    if dof_cols.is_empty() {
        return Err(perr(
            file,
            hline,
            "the header has no degree-of-freedom column besides `t` and `demo`",
        ));
    }
    // Demonstrations in order of first appearance: (label, first line, times, rows).
    type Group = (String, usize, Vec<f64>, Vec<f64>);
    let mut groups: Vec<Group> = Vec::new();
    for (ln, line) in lines {
        let fields: Vec<&str> = line.split(',').map(|s| s.trim()).collect();
        if fields.len() != names.len() {
            return Err(perr(
                file,
                ln,
                format!(
                    "expected {} fields as in the header, found {}",
                    names.len(),
                    fields.len()
                ),
            ));
        }
        let number = |c: usize| -> Result<f64> {
            fields[c]
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    perr(
                        file,
                        ln,
                        format!(
                            "column `{}` must be a finite number, found \"{}\"",
                            excerpt(names[c]),
                            excerpt(fields[c])
                        ),
                    )
                })
        };
        let t = number(t_col)?;
        let label = demo_col.map(|c| fields[c].to_string()).unwrap_or_default();
        let g = match groups.iter().position(|g| g.0 == label) {
            Some(g) => g,
            None => {
                groups.push((label.clone(), ln, Vec::new(), Vec::new()));
                groups.len() - 1
            }
        };
        if let Some(&prev) = groups[g].2.last() {
            if t <= prev {
                let which = if demo_col.is_some() {
                    format!(" in demo {}", excerpt(&label))
                } else {
                    String::new()
                };
                return Err(perr(
                    file,
                    ln,
                    format!("time must increase{which}: t = {t} follows t = {prev}"),
                ));
            }
        }
        let mut row = Vec::with_capacity(dof_cols.len());
        for &c in &dof_cols {
            row.push(number(c)?);
        }
        groups[g].2.push(t);
        groups[g].3.extend(row);
    }
    if groups.is_empty() {
        return Err(perr(file, hline, "the file has a header but no data rows"));
    }
    groups
        .into_iter()
        .map(|(_, ln, times, rows)| {
            let n = times.len();
            let pos = Matrix::from_row_slice(n, dof_cols.len(), &rows);
            Trajectory::new(times, pos).map_err(|e| perr(file, ln, e.to_string()))
        })
        .collect()
}

/// The CSV text `save_demos` writes: header `demo,t,q1,…,qn` (the `demo`
/// column only when there is more than one trajectory), full precision.
pub fn format_demos(trajs: &[Trajectory]) -> Result<String> {
    let first = trajs
        .first()
        .ok_or_else(|| Error::invalid("save_demos needs at least one trajectory, got 0"))?;
    let dof = first.dof();
    if let Some((i, t)) = trajs.iter().enumerate().find(|(_, t)| t.dof() != dof) {
        return Err(Error::invalid(format!(
            "all demonstrations must have the same number of degrees of freedom: the first has {dof}, number {i} has {}",
            t.dof()
        )));
    }
    let many = trajs.len() > 1;
    let mut s = String::new();
    if many {
        s.push_str("demo,");
    }
    s.push('t');
    for d in 0..dof {
        s.push_str(&format!(",q{}", d + 1));
    }
    s.push('\n');
    for (k, tr) in trajs.iter().enumerate() {
        for (i, t) in tr.times().iter().enumerate() {
            if many {
                s.push_str(&format!("{k},"));
            }
            // `{:?}` prints the shortest text that reads back to the same f64.
            s.push_str(&format!("{t:?}"));
            for d in 0..dof {
                s.push_str(&format!(",{:?}", tr.positions()[(i, d)]));
            }
            s.push('\n');
        }
    }
    Ok(s)
}

/// Write demonstrations to one CSV file (atomically) in the format `load_demos` reads.
pub fn save_demos(trajs: &[Trajectory], path: &Path) -> Result<()> {
    let text = format_demos(trajs)?;
    crate::io::write_atomic(path, text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_demo_column() {
        let a = Trajectory::new(
            vec![0.0, 0.1, 0.3],
            Matrix::from_fn(3, 2, |i, j| (i * 2 + j) as f64 / 3.0),
        )
        .unwrap();
        let b = Trajectory::new(
            vec![0.0, 0.5],
            Matrix::from_fn(2, 2, |i, j| -((i + j) as f64) * 0.1),
        )
        .unwrap();
        let text = format_demos(&[a.clone(), b.clone()]).unwrap();
        let back = parse_demos(&text, "x.csv").unwrap();
        assert_eq!(back, vec![a.clone(), b]);
        let single =
            parse_demos(&format_demos(std::slice::from_ref(&a)).unwrap(), "y.csv").unwrap();
        assert_eq!(single, vec![a]);
        // Column order is free; `demo` labels may be words; blank lines are skipped.
        let t = parse_demos("x,demo,t\n1,left,0\n\n2,right,0\n3,left,1\n", "z.csv").unwrap();
        assert_eq!(t.len(), 2);
        assert_eq!(t[0].positions()[(1, 0)], 3.0);
        assert_eq!(t[1].len(), 1);
    }

    #[test]
    fn malformed_files_name_file_and_line() {
        let cases = [
            ("t,q\n0,1\n1,2,3\n", 3, "expected 2 fields"),
            (
                "t,q\n0,1\n1,abc\n",
                3,
                "column `q` must be a finite number, found \"abc\"",
            ),
            ("time,q\n0,1\n", 1, "no `t` column"),
            ("t,q\n0,1\n0.5,1\n0.5,2\n", 4, "time must increase"),
            ("t,q\n", 1, "no data rows"),
            ("", 0, "empty"),
            ("t,demo\n0,1\n", 1, "no degree-of-freedom column"),
            ("demo,t,q\na,0,1\nb,0,1\na,0,2\n", 4, "in demo a"),
        ];
        for (text, line, want) in cases {
            let e = parse_demos(text, "bad.csv").unwrap_err();
            match &e {
                Error::Parse { file, line: l, msg } => {
                    assert_eq!(file, "bad.csv");
                    assert_eq!(*l, line, "{msg}");
                    assert!(msg.contains(want), "{msg:?} should contain {want:?}");
                }
                other => panic!("expected a parse error, got {other:?}"),
            }
            assert!(e.to_string().starts_with(&format!("bad.csv:{line}:")));
        }
        assert!(format_demos(&[]).is_err());
    }
}
