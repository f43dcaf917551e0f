//! The storm reading of `atc-nyc` diagnosis folders as Markdown (thesis
//! §6.4, the analogue of Fig. 6.6): the posterior of each airport's mean
//! service time (and, with `--cancellations`, each origin's base
//! cancellation rate) at the nominal label and at the storm label, pooled
//! over the folders' seeds from their `posterior-nominal.csv` and
//! `posterior-calibrated.csv`, then the weather check against the data's
//! hourly weather ([`crate::diagnose::atc::weather`]).

use crate::diagnose::atc::data::{self, Date};
use crate::diagnose::atc::storm::{cancellation_reading, reading_markdown, storm_reading};
use crate::diagnose::atc::weather::{CheckDays, check_markdown};
use crate::diagnose::atc::{AtcNyc, AtcOptions, FlightData};
use crate::error::{Error, Result};
use crate::report::diagnose::SeedManifest;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// The sample rows of one posterior file, checked against the model's
/// latent names.
fn rows(path: &Path, names: &[String]) -> Result<Vec<Vec<f64>>> {
    let t = crate::report::csv::read_results(path)?;
    if t.columns != names {
        return Err(Error::input(format!(
            "{}: columns {:?} are not the model's latents {names:?}",
            path.display(),
            t.columns
        )));
    }
    Ok(t.rows)
}

/// The reading of the per-seed folders `seeds` (one diagnosis, same settings).
pub fn storm_markdown(seeds: &[PathBuf]) -> Result<String> {
    let first = seeds
        .first()
        .ok_or_else(|| Error::input("storm reading: no finished seed folder".to_string()))?;
    let m = SeedManifest::read(first)?;
    let cancellations = m.config()["cancellations"].as_bool().unwrap_or(false);
    let model = AtcNyc::new(AtcOptions {
        cancellations,
        ..Default::default()
    })?;
    let (net, layout) = (model.network(), model.layout());
    let (mut nominal, mut storm) = (Vec::new(), Vec::new());
    for d in seeds {
        nominal.extend(rows(&d.join("posterior-nominal.csv"), &layout.names)?);
        storm.extend(rows(&d.join("posterior-calibrated.csv"), &layout.names)?);
    }
    let service = storm_reading(net, layout, &nominal, &storm);
    let cancel = cancellation_reading(net, layout, &nominal, &storm);
    let fd = FlightData::embedded()?;
    let weather = data::read_daily_weather(data::WEATHER_NAME, data::WEATHER_CSV)?;
    let method = m.config()["method"].as_str().unwrap_or("?").to_string();
    let dates = |v: &[Date]| {
        v.iter()
            .map(|d| d.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# atc-nyc storm reading ({method}{})\n\nPosterior samples: {} per label, pooled over {} seed(s) ({}). Nominal label 0_K; storm label: the run's evaluation label (c* for CALNF). Storm training days: {}; held out: {}; nominal training days: {}.\n",
        if cancellations {
            ", --cancellations"
        } else {
            ""
        },
        storm.len(),
        seeds.len(),
        seeds
            .iter()
            .filter_map(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()))
            .collect::<Vec<_>>()
            .join(", "),
        dates(&fd.split.anomaly),
        dates(&fd.split.anomaly_eval),
        dates(&fd.split.nominal),
    );
    s.push_str("## Mean service time per airport (hours)\n\n");
    s.push_str(&reading_markdown(&service, "h"));
    if !cancel.is_empty() {
        s.push_str("\n## Base cancellation rate per origin (p_c)\n\n");
        s.push_str(&reading_markdown(&cancel, "p_c"));
    }
    s.push_str("\n## Weather and cancellations in the data (New York origins)\n\n");
    let origins: Vec<String> = net
        .origins
        .iter()
        .map(|&o| net.airports[o].clone())
        .collect();
    s.push_str(&check_markdown(
        &origins,
        &CheckDays {
            nominal: &fd.split.nominal,
            anomaly: &fd.split.anomaly,
            anomaly_eval: &fd.split.anomaly_eval,
        },
        &weather,
        &fd.records,
        &service,
        &cancel,
    ));
    Ok(s)
}
