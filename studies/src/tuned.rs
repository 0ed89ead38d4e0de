//! `auv tune`'s files: `tuned.toml` (the scenario's own text with the tuned gains written
//! in, so it loads with `auv sim --scenario DIR/tuned.toml` and keeps the comments),
//! `history.csv` and `comparison.md`.

use auv_shared::scenario::{self, Scenario, Source};
use auv_shared::AXES;
use toml_edit::{value, Array, DocumentMut, Item, Table};

use super::gains::gain_names;
use super::objective::Cost;
use super::report::num;
use super::tune::{HistoryRow, TuneConfig, TuneResult};

/// The tuned scenario's text, checked by loading it back: it must give `expected`.
pub fn tuned_toml(
    src: &Source,
    cfg: &TuneConfig,
    r: &TuneResult,
    expected: &Scenario,
) -> anyhow::Result<String> {
    let mut doc: DocumentMut = src
        .text
        .parse()
        .map_err(|e| anyhow::anyhow!("{}: {e}", src.file))?;
    let name = format!("{}-tuned", cfg.scenario.name);
    doc["name"] = value(name.clone());
    let partial = match r.interrupted {
        true => format!(
            "; PARTIAL: interrupted after {} of {} runs",
            r.evaluations, cfg.budget
        ),
        false => String::new(),
    };
    doc["description"] = value(format!(
        "{}; gains tuned by auv tune (seed {}, {} runs, objective {}){partial}",
        cfg.scenario.description,
        cfg.seed,
        r.evaluations,
        cfg.weights.describe()
    ));
    doc["duration_s"] = value(cfg.scenario.duration_s);
    let kind = cfg.kind.as_str();
    if doc.get("controller").and_then(Item::as_table).is_none() {
        doc["controller"] = Item::Table(Table::new());
    }
    let controller = doc["controller"].as_table_mut().expect("a table");
    controller["kind"] = value(kind);
    let section = kind.replace('-', "_");
    if controller.get(&section).and_then(Item::as_table).is_none() {
        controller[section.as_str()] = Item::Table(Table::new());
    }
    let gains = controller[section.as_str()]
        .as_table_mut()
        .expect("a table");
    for (i, (name, v)) in gain_names(cfg.kind).iter().zip(&r.tuned_gains).enumerate() {
        let mut a = Array::new();
        for x in v {
            a.push(*x);
        }
        gains[*name] = value(a);
        // The comments above the old gains described them, not these.
        if let Some(mut key) = gains.key_mut(name) {
            key.leaf_decor_mut().set_prefix(if i == 0 {
                "# Tuned by auv tune, order x y z phi theta psi.\n"
            } else {
                ""
            });
        }
    }
    let text = format!(
        "# Tuned by `auv tune --scenario {} --controller {kind} --budget {} --seed {}{}`\n# from {}.\n{doc}",
        cfg.scenario.name,
        cfg.budget,
        cfg.seed,
        robust_flag(cfg),
        src.file
    );
    let back = scenario::parse(&text, "tuned.toml", "tuned")
        .map_err(|e| anyhow::anyhow!("the tuned scenario does not load back: {e}"))?;
    let mut want = expected.clone();
    want.name = name;
    want.description = back.description.clone();
    anyhow::ensure!(
        back == want,
        "the tuned scenario does not load back as the scenario that was evaluated"
    );
    Ok(text)
}

pub fn history_csv(h: &[HistoryRow]) -> String {
    let mut out = String::from("iteration,evaluations,best_cost\n");
    for r in h {
        out.push_str(&format!(
            "{},{},{}\n",
            r.generation, r.evaluations, r.best_cost
        ));
    }
    out
}

fn gains_table(names: &[&str], start: &[[f64; 6]], tuned: &[[f64; 6]]) -> String {
    let mut out = String::from("| gain | axis | start | tuned |\n|---|---|---|---|\n");
    for ((n, a), b) in names.iter().zip(start).zip(tuned) {
        for i in 0..6 {
            out.push_str(&format!("| `{n}` | {} | {} | {} |\n", AXES[i], a[i], b[i]));
        }
    }
    out
}

fn measures_table(a: &Cost, b: &Cost) -> String {
    let mut out = String::from("| measure | axis | start | tuned |\n|---|---|---|---|\n");
    let rows: [(&str, Box<dyn Fn(&Cost, usize) -> Option<f64>>, &str); 6] = [
        (
            "settling time (s)",
            Box::new(|c, i| c.metrics.settling_time_s[i]),
            "never",
        ),
        ("RMS error", Box::new(|c, i| c.metrics.rms_error[i]), "-"),
        ("max error", Box::new(|c, i| c.metrics.max_error[i]), "-"),
        (
            "overshoot",
            Box::new(|c, i| Some(c.metrics.overshoot[i])),
            "-",
        ),
        (
            "peak tau",
            Box::new(|c, i| Some(c.metrics.peak_tau[i])),
            "-",
        ),
        ("RMS of dtau", Box::new(|c, i| c.metrics.rms_dtau[i]), "-"),
    ];
    for (label, f, none) in &rows {
        for i in 0..6 {
            out.push_str(&format!(
                "| {label} | {} | {} | {} |\n",
                AXES[i],
                num(f(a, i), none),
                num(f(b, i), none)
            ));
        }
    }
    out
}

pub fn comparison_md(cfg: &TuneConfig, r: &TuneResult) -> String {
    let names = gain_names(cfg.kind);
    let state = |c: &Cost| match c.diverged_at_s {
        Some(t) => format!("diverged at {t} s"),
        None => "held".into(),
    };
    let terms = |c: &Cost| {
        c.terms
            .iter()
            .map(|t| num(Some(*t), "-"))
            .collect::<Vec<_>>()
            .join(" | ")
    };
    format!(
        "# `auv tune`: {} ({}), {} s simulated\n\n\
         - objective `{}`: J = w_settle sum t_s + w_ise sum int e^2 dt + w_overshoot sum overshoot + w_chatter sum rms(dtau) (a run that diverges: J = inf)\n\
         - CMA-ES, seed {}, {} runs ({} generations){}{}\n\n\
         | | J | settle term | ISE term | overshoot term | chatter term | run |\n|---|---|---|---|---|---|---|\n\
         | start | {} | {} | {} |\n| tuned | {} | {} | {} |\n\n\
         ## Gains\n\n{}\n## Sec. 8 measures (window {:?} s, band {})\n\n{}",
        cfg.scenario.name,
        cfg.kind.as_str(),
        cfg.scenario.duration_s,
        cfg.weights.describe(),
        cfg.seed,
        r.evaluations,
        r.history.len() - 1,
        r.stopped_early
            .as_ref()
            .map(|w| format!(", stopped early: {w}"))
            .unwrap_or_default(),
        match (cfg.robust.samples.len(), cfg.robust.quantile) {
            (0, _) => String::new(),
            (n, q) if q >= 1.0 => format!("\n- robust: each J is the worst of {n} seeded vehicles (mass, damping, added mass +-30 %, thruster time x0.5 to x2), and each run below is that worst one"),
            (n, q) => format!("\n- robust: each J is the {}-th smallest of {n} seeded vehicles (quantile {q}; mass, damping, added mass +-30 %, thruster time x0.5 to x2), and each run below is that one", ((q * n as f64).ceil() as usize).clamp(1, n)),
        },
        num(finite(r.start.total), "inf"),
        terms(&r.start),
        state(&r.start),
        num(finite(r.tuned.total), "inf"),
        terms(&r.tuned),
        state(&r.tuned),
        gains_table(names, &r.start_gains, &r.tuned_gains),
        cfg.scenario.metrics.window_s,
        cfg.scenario.metrics.settle_band,
        measures_table(&r.start, &r.tuned),
    )
}

/// The flags beyond scenario, controller, budget and seed that decide the result (so the
/// command in the file makes the file again): `--duration`, `--population`, `--sigma`,
/// `--per-axis`, `--objective`, `--robust N` and its quantile.
fn robust_flag(cfg: &TuneConfig) -> String {
    let mut f = format!(" --duration {}", cfg.scenario.duration_s);
    if let Some(p) = cfg.population {
        f += &format!(" --population {p}");
    }
    if cfg.sigma != 0.3 {
        f += &format!(" --sigma {}", cfg.sigma);
    }
    if cfg.space.dims.len() > 2 * gain_names(cfg.kind).len() {
        f += " --per-axis";
    }
    if cfg.weights != super::objective::Weights::default() {
        f += &format!(" --objective {}", cfg.weights.describe());
    }
    match (cfg.robust.samples.len(), cfg.robust.quantile) {
        (0, _) => {}
        (n, q) if q >= 1.0 => f += &format!(" --robust {n}"),
        (n, q) => f += &format!(" --robust {n} --robust-quantile {q}"),
    }
    f
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}
