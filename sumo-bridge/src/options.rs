//! SUMO's command line for an experiment: the user's sumocfg settings win unless the experiment
//! (or the command line) sets an option explicitly, and then a note says so.
//!
//! Order of precedence, highest first: the experiment's `sumo_options`; what the experiment or
//! the command line sets (`--step-length` = the case's MPC period, `seed`, `background` as
//! `--scale`, `--fcd-output`, `--collision-output`); the sumocfg; the bridge's defaults
//! (collisions as physical overlaps, reported and not teleported, junctions checked; no step
//! log). One option is given once: SUMO refuses a repeated one ("already set").

use quick_xml::events::Event;
use quick_xml::Reader;
use std::path::{Path, PathBuf};

/// Errors reading the sumocfg.
#[derive(Debug, thiserror::Error)]
pub enum OptionsError {
    #[error("{path}: cannot read: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: XML at byte {pos}: {msg}")]
    Xml { path: PathBuf, pos: u64, msg: String },
}

/// The options a sumocfg sets (`<step-length value="0.05"/>` → ("step-length", "0.05")),
/// with file names as written (SUMO takes them relative to the sumocfg).
pub fn read_sumocfg(path: &Path) -> Result<Vec<(String, String)>, OptionsError> {
    let text = std::fs::read_to_string(path).map_err(|source| OptionsError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut reader = Reader::from_str(&text);
    let mut out = vec![];
    let mut depth = 0usize;
    loop {
        let pos = reader.buffer_position();
        let xml = |e: quick_xml::Error| OptionsError::Xml {
            path: path.to_path_buf(),
            pos,
            msg: e.to_string(),
        };
        match reader.read_event().map_err(xml)? {
            Event::Start(_) => depth += 1,
            Event::End(_) => depth = depth.saturating_sub(1),
            // options are the empty elements inside <configuration>, in a section or not (SUMO
            // reads both)
            Event::Empty(e) if depth >= 1 => {
                let name = String::from_utf8_lossy(e.name().as_ref()).into_owned();
                for a in e.attributes().flatten() {
                    if a.key.as_ref() == b"value" {
                        let v = a.unescape_value().map_err(xml)?.into_owned();
                        out.push((name.clone(), v));
                    }
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    Ok(out)
}

/// Who set an option.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Origin {
    /// The bridge's default (only when the sumocfg does not set it).
    Default,
    /// The experiment file or the command line.
    Experiment,
    /// The experiment's `sumo_options`.
    Extra,
}

/// The merged options: (name without dashes, value, origin), in the order given.
#[derive(Clone, Debug, Default)]
pub struct CommandLine {
    opts: Vec<(String, Option<String>, Origin)>,
    cfg: Vec<(String, String)>,
    /// What overrides the sumocfg (printed by the run).
    pub notes: Vec<String>,
}

impl CommandLine {
    pub fn new(sumocfg: Vec<(String, String)>) -> Self {
        CommandLine {
            cfg: sumocfg,
            ..Default::default()
        }
    }

    /// The sumocfg's value of an option.
    pub fn from_cfg(&self, name: &str) -> Option<&str> {
        self.cfg.iter().rev().find(|(n, _)| n == name).map(|(_, v)| v.as_str())
    }

    /// The value in force of an option (set here, else the sumocfg's).
    pub fn value(&self, name: &str) -> Option<&str> {
        match self.opts.iter().rev().find(|(n, _, _)| n == name) {
            Some((_, v, _)) => v.as_deref().or(Some("true")),
            None => self.from_cfg(name),
        }
    }

    /// Set an option; `why` says why (in the note when it overrides the sumocfg).
    pub fn set(&mut self, name: &str, value: &str, origin: Origin, why: &str) {
        if origin == Origin::Default && self.from_cfg(name).is_some() {
            return; // the user's setting wins over a default
        }
        if let Some(i) = self.opts.iter().position(|(n, _, _)| n == name) {
            if self.opts[i].2 == Origin::Extra && origin != Origin::Extra {
                return; // sumo_options win
            }
            self.opts.remove(i);
        }
        if origin != Origin::Default {
            if let Some(old) = self.from_cfg(name).filter(|old| *old != value) {
                self.notes.push(format!("--{name} {value} ({why}) overrides the sumocfg's {old}"));
            }
        }
        self.opts.push((name.to_string(), Some(value.to_string()), origin));
    }

    /// Add the experiment's `sumo_options` (`--name value`, `--name=value`, or a bare flag).
    pub fn extra(&mut self, tokens: &[String]) {
        let mut i = 0;
        while i < tokens.len() {
            let t = tokens[i].trim_start_matches('-');
            let (name, value) = match t.split_once('=') {
                Some((n, v)) => (n.to_string(), Some(v.to_string())),
                None if i + 1 < tokens.len() && !tokens[i + 1].starts_with("--") => {
                    i += 1;
                    (t.to_string(), Some(tokens[i].clone()))
                }
                None => (t.to_string(), None),
            };
            let value_text = value.as_deref().unwrap_or("");
            for (_, old, _) in self.opts.iter().filter(|(n, _, o)| *n == name && *o != Origin::Default) {
                let old = old.as_deref().unwrap_or("");
                self.notes.push(format!(
                    "--{name} {value_text} (sumo_options) overrides the command line's or the experiment's {old}"
                ));
            }
            self.opts.retain(|(n, _, _)| *n != name);
            if let Some(old) = self.from_cfg(&name) {
                self.notes.push(format!(
                    "--{name} {} (sumo_options) overrides the sumocfg's {old}",
                    value.as_deref().unwrap_or("")
                ));
            }
            self.opts.push((name, value, Origin::Extra));
            i += 1;
        }
    }

    /// The arguments after `-c FILE`.
    pub fn args(&self) -> Vec<String> {
        let mut a = vec![];
        for (n, v, _) in &self.opts {
            a.push(format!("--{n}"));
            if let Some(v) = v {
                a.push(v.clone());
            }
        }
        a
    }
}

/// Option names whose values are file names (SUMO's `-file`, `-files`, `-output`, `-log`
/// options and `output-prefix`).
fn is_path_option(name: &str) -> bool {
    ["-file", "-files", "-output", "-log", "output-prefix"]
        .iter()
        .any(|s| name.ends_with(s))
        || name == "log"
}

/// `sumo_options` with relative file names taken from `dir` (the experiment file's folder), as
/// `sumocfg` and `case` are.
pub fn relative_to(tokens: &[String], dir: &Path) -> Vec<String> {
    let mut out = Vec::with_capacity(tokens.len());
    let fix = |v: &str| -> String {
        v.split(',')
            .map(|p| {
                let pb = Path::new(p);
                if p.is_empty() || pb.is_absolute() {
                    p.to_string()
                } else {
                    dir.join(pb).display().to_string()
                }
            })
            .collect::<Vec<_>>()
            .join(",")
    };
    let mut i = 0;
    while i < tokens.len() {
        let t = &tokens[i];
        let name = t.trim_start_matches('-');
        if let Some((n, v)) = name.split_once('=').filter(|(n, _)| is_path_option(n)) {
            out.push(format!("--{n}={}", fix(v)));
        } else if t.starts_with("--") && is_path_option(name) && i + 1 < tokens.len() {
            out.push(t.clone());
            out.push(fix(&tokens[i + 1]));
            i += 1;
        } else {
            out.push(t.clone());
        }
        i += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sumocfg_wins_over_defaults_and_loses_to_the_experiment() {
        let cfg = vec![
            ("step-length".to_string(), "0.1".to_string()),
            ("collision.action".to_string(), "teleport".to_string()),
        ];
        let mut c = CommandLine::new(cfg);
        c.set("collision.action", "warn", Origin::Default, "bridge default");
        c.set("collision.check-junctions", "true", Origin::Default, "bridge default");
        c.set("step-length", "0.05", Origin::Experiment, "the case's MPC period");
        c.extra(&["--no-warnings".into(), "false".into(), "--seed=7".into()]);
        c.set("seed", "42", Origin::Experiment, "experiment");
        let a = c.args();
        assert!(!a.contains(&"collision.action".to_string()) && !a.iter().any(|x| x == "--collision.action"));
        assert_eq!(c.value("collision.action"), Some("teleport"));
        assert_eq!(c.value("collision.check-junctions"), Some("true"));
        assert_eq!(c.value("step-length"), Some("0.05"));
        assert_eq!(c.value("seed"), Some("7"), "sumo_options win");
        assert_eq!(a.iter().filter(|x| *x == "--no-warnings").count(), 1);
        assert_eq!(c.notes.len(), 1, "{:?}", c.notes);
        assert!(c.notes[0].contains("step-length 0.05") && c.notes[0].contains("0.1"));
    }

    #[test]
    fn sumo_options_overriding_the_command_line_are_noted() {
        let mut c = CommandLine::new(vec![]);
        c.set("fcd-output", "out/fcd.xml", Origin::Experiment, "--fcd");
        c.set("no-step-log", "true", Origin::Default, "bridge default");
        c.extra(&["--fcd-output".into(), "mine.xml".into(), "--no-step-log".into(), "false".into()]);
        assert_eq!(c.value("fcd-output"), Some("mine.xml"));
        assert_eq!(c.notes.len(), 1, "{:?}", c.notes);
        assert!(
            c.notes[0].contains("--fcd-output mine.xml") && c.notes[0].contains("out/fcd.xml"),
            "{:?}",
            c.notes
        );
    }

    #[test]
    fn options_outside_a_section_are_read() {
        let dir = std::env::temp_dir().join(format!("ecam-sumocfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let cfg = dir.join("plain.sumocfg");
        std::fs::write(
            &cfg,
            r#"<configuration><net-file value="a.net.xml"/><input><route-files value="r.rou.xml"/></input></configuration>"#,
        )
        .expect("write");
        let o = read_sumocfg(&cfg).expect("read");
        std::fs::remove_dir_all(&dir).ok();
        assert_eq!(
            o,
            [
                ("net-file".to_string(), "a.net.xml".to_string()),
                ("route-files".to_string(), "r.rou.xml".to_string())
            ]
        );
    }

    #[test]
    fn file_names_in_sumo_options_are_relative_to_the_experiment() {
        let t: Vec<String> = [
            "--additional-files",
            "a.xml,/abs/b.xml",
            "--lanechange.duration",
            "1",
            "--tripinfo-output=t.xml",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let r = relative_to(&t, Path::new("/x/y"));
        assert_eq!(
            r,
            [
                "--additional-files",
                "/x/y/a.xml,/abs/b.xml",
                "--lanechange.duration",
                "1",
                "--tripinfo-output=/x/y/t.xml"
            ]
        );
    }
}
