//! `[study]`: the keys `auv tune` and `auv sweep` may read from a scenario file. What those
//! commands need of the loader (the source text, the loader's checks on a scenario changed
//! in memory) is the loader's: `load::load_with_source`, `load::revalidate`.

use std::collections::BTreeMap;

use serde::Deserialize;

/// `[study]`, optional; the command line takes precedence over it.
#[derive(Clone, Debug, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StudySection {
    pub tune: TuneSection,
    pub sweep: SweepSection,
}

/// `[study.tune]`.
#[derive(Clone, Debug, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TuneSection {
    /// Search bounds per gain of the controller, e.g. `kp = [1.0, 1000.0]` (both > 0: the
    /// search is log-scaled). Gains not named keep the built-in bounds.
    pub bounds: BTreeMap<String, [f64; 2]>,
}

/// `[study.sweep]`.
#[derive(Clone, Debug, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SweepSection {
    /// What `--vary` takes: `KEY=LOW..HIGH[:N]` or `KEY*=LOW..HIGH[:N]`.
    pub vary: Vec<String>,
    /// A random sample of this many points instead of the grid.
    pub samples: Option<u64>,
    pub seed: Option<u64>,
}

#[cfg(test)]
mod tests {
    use super::super::load::{self, load_with_source, revalidate};

    #[test]
    fn every_builtin_has_its_source_and_parses_to_what_load_gives() {
        for name in load::builtin_names() {
            let (s, src) = load_with_source(name).unwrap();
            assert_eq!(s, load::load(name).unwrap(), "{name}");
            assert!(src.text.contains("[controller]"), "{name}");
        }
    }

    #[test]
    fn revalidate_refuses_what_the_loader_refuses() {
        let mut s = load::load("paper").unwrap();
        assert!(revalidate(&s).is_ok());
        s.vehicle.m = 0.0;
        assert!(revalidate(&s).is_err());
        let mut s = load::load("paper").unwrap();
        s.controller.pid_ftsmc.as_mut().unwrap().kp[0] = -1.0;
        let (key, _) = revalidate(&s).unwrap_err();
        assert_eq!(key, "controller.pid_ftsmc.kp");
    }

    #[test]
    fn a_study_section_parses_and_unknown_keys_in_it_are_refused() {
        let base = load_with_source("paper").unwrap().1.text;
        let ok = format!(
            "{base}\n[study.sweep]\nvary = [\"vehicle.m*=0.7..1.3:3\"]\nseed = 4\n\n[study.tune.bounds]\nkp = [1.0, 500.0]\n"
        );
        let s = load::parse(&ok, "t.toml", "t").unwrap();
        assert_eq!(
            s.study.sweep.vary,
            vec!["vehicle.m*=0.7..1.3:3".to_string()]
        );
        assert_eq!(s.study.tune.bounds["kp"], [1.0, 500.0]);
        let bad = format!("{base}\n[study.sweep]\nvaryy = []\n");
        let e = load::parse(&bad, "t.toml", "t").unwrap_err().to_string();
        assert!(e.contains("study.sweep.varyy"), "{e}");
    }
}
