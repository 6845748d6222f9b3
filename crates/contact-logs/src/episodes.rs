//! Contact episodes of an estimated log, for the summary table: maximal runs of samples in contact, runs
//! separated by less than a gap (a force dipping under the detection threshold for a moment) merged into
//! one.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use contact_core::Kind;
use contact_core::handling::{Mode, Nature};

use crate::Error;
use crate::error_distribution::ErrorDistribution;
use crate::mcap_source::McapBytes;

/// What one estimated sample contributes to the summary.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    /// Log time [ns].
    pub time: u64,
    /// What the estimate found: no contact, a unique point, a solution set, ….
    pub kind: Kind,
    /// Link of the selected candidate.
    pub link: Option<usize>,
    /// |F| of the selected candidate [N] where the torques determine the contact (not for a solution set,
    /// whose members' forces range up to the 10 kN cap far from the contact).
    pub force: Option<f64>,
    /// Link of the (nearest) true contact, when the log has a truth that is active at this sample.
    pub true_link: Option<usize>,
    /// Distance from the selected point to the nearest true contact point [m].
    pub error: Option<f64>,
    /// How long the true contact has lasted at this sample \[s\].
    pub contact_age: Option<f64>,
    /// Soft/Hard by the true contact's stiffness, when the truth gives one.
    pub true_nature: Option<Nature>,
    /// Largest |F| of the true contacts at this sample \[N\].
    pub true_force: Option<f64>,
    /// Soft/Hard as the interaction handler sees the contact at this sample (`--handle`; `None` before
    /// its verdict, and without the handler).
    pub nature: Option<Nature>,
    /// The handler's behaviour mode after this sample (`--handle`; `None` without the handler).
    pub mode: Option<Mode>,
}

/// One contact episode of a log: a run of samples in contact, as the summary lists it.
#[derive(Clone, Debug, PartialEq)]
pub struct Episode {
    /// First log time in contact [ns].
    pub start: u64,
    /// Last log time in contact [ns].
    pub end: u64,
    /// Samples in contact.
    pub samples: usize,
    /// The most frequent selected link (`None`: nothing selected in the episode).
    pub link: Option<usize>,
    /// Largest determined selected |F| [N] (`None`: no sample of the episode determines one).
    pub peak_force: Option<f64>,
    /// The most frequent estimate kind.
    pub kind: &'static str,
    /// The most frequent true link, when the log has a truth.
    pub true_link: Option<usize>,
    /// Median selected-point error [m] (within [`ErrorDistribution`]'s 0.0085 %), when the log has a truth.
    pub median_error: Option<f64>,
    /// The handler's Soft/Hard verdict, the first of the episode (`--handle`).
    pub nature: Option<Nature>,
    /// The most frequent Soft/Hard of the truth's stiffness.
    pub true_nature: Option<Nature>,
}

/// The episodes of a log's outcomes as they come in time order: samples with a detected contact, runs closer
/// than `gap` [ns] joined. What is held is the episode under way — counts and an error histogram, not its
/// samples — and the episodes found.
pub struct EpisodeFinder {
    gap: u64,
    current: Option<Running>,
    found: Vec<Episode>,
}

/// The episode under way.
struct Running {
    start: u64,
    end: u64,
    samples: usize,
    links: BTreeMap<usize, usize>,
    kinds: BTreeMap<&'static str, usize>,
    true_links: BTreeMap<usize, usize>,
    true_natures: BTreeMap<Nature, usize>,
    peak_force: Option<f64>,
    errors: ErrorDistribution,
    nature: Option<Nature>,
}

impl EpisodeFinder {
    /// A finder joining runs of contact closer than `gap` [ns] into one episode.
    pub fn new(gap: u64) -> Self {
        Self {
            gap,
            current: None,
            found: Vec::new(),
        }
    }

    /// Takes the next sample's outcome, in time order: a sample in contact joins the episode under way,
    /// or starts a new one when it comes more than `gap` after it; a sample without contact is passed
    /// over.
    pub fn push(&mut self, o: &Outcome) {
        if o.kind == Kind::NoContact {
            return;
        }
        if let Some(running) = self
            .current
            .take_if(|r| o.time.saturating_sub(r.end) > self.gap)
        {
            self.found.push(running.episode());
        }
        let running = self.current.get_or_insert_with(|| Running {
            start: o.time,
            end: o.time,
            samples: 0,
            links: BTreeMap::new(),
            kinds: BTreeMap::new(),
            true_links: BTreeMap::new(),
            true_natures: BTreeMap::new(),
            peak_force: None,
            errors: ErrorDistribution::default(),
            nature: None,
        });
        running.end = o.time;
        running.samples += 1;
        count(&mut running.links, o.link);
        count(&mut running.kinds, Some(o.kind.as_str()));
        count(&mut running.true_links, o.true_link);
        count(&mut running.true_natures, o.true_nature);
        if let Some(f) = o.force {
            running.peak_force = Some(running.peak_force.map_or(f, |peak| peak.max(f)));
        }
        if let Some(e) = o.error {
            running.errors.push(e);
        }
        running.nature = running.nature.or(o.nature);
    }

    /// The episodes, the one under way closed.
    pub fn finish(mut self) -> Vec<Episode> {
        self.found.extend(self.current.take().map(|r| r.episode()));
        self.found
    }
}

/// Counts `value`, if any.
fn count<T: Ord>(counts: &mut BTreeMap<T, usize>, value: Option<T>) {
    if let Some(value) = value {
        *counts.entry(value).or_default() += 1;
    }
}

/// The value seen most often (the smallest on a tie, so the result does not depend on order).
fn most_frequent<T: Ord + Copy>(counts: &BTreeMap<T, usize>) -> Option<T> {
    let best = counts.values().copied().max()?;
    counts.iter().find(|(_, c)| **c == best).map(|(v, _)| *v)
}

impl Running {
    fn episode(self) -> Episode {
        Episode {
            start: self.start,
            end: self.end,
            samples: self.samples,
            link: most_frequent(&self.links),
            peak_force: self.peak_force,
            kind: most_frequent(&self.kinds).unwrap_or("no_contact"),
            true_link: most_frequent(&self.true_links),
            median_error: (!self.errors.is_empty()).then(|| self.errors.quantile(0.5)),
            nature: self.nature,
            true_nature: most_frequent(&self.true_natures),
        }
    }
}

/// The first column of the summary table (`--summary`), before [`LOG_COLUMNS`].
pub const FILE_COLUMN: &str = "file";

/// The columns of one log's episode table, the one stored in its output ([`EPISODES_METADATA`]): the
/// summary's but the file, which the output does not know (a log given as bytes has none, and an output
/// must not depend on where its input was read from).
pub const LOG_COLUMNS: [&str; 11] = [
    "episode",
    "start_s",
    "end_s",
    "samples",
    "link",
    "peak_force_n",
    "kind",
    "true_link",
    "median_error_mm",
    "nature",
    "true_nature",
];

/// The name of the output's MCAP metadata record that holds its episode table, as CSV under the key
/// [`EPISODES_KEY`].
pub const EPISODES_METADATA: &str = "contactid.episodes";
/// The key of the episode table, as CSV, in the [`EPISODES_METADATA`] record.
pub const EPISODES_KEY: &str = "csv";

/// The fields of the `number`-th (1-based) episode under [`LOG_COLUMNS`], as the summary writes them: times
/// in s to the ms, force in N to 0.1 N, error in mm to 0.1 mm, absent values empty.
pub fn fields(number: usize, e: &Episode) -> [String; 11] {
    let optional = |v: Option<usize>| v.map_or(String::new(), |v| v.to_string());
    [
        number.to_string(),
        format!("{:.3}", e.start as f64 * 1e-9),
        format!("{:.3}", e.end as f64 * 1e-9),
        e.samples.to_string(),
        optional(e.link),
        e.peak_force.map_or(String::new(), |f| format!("{f:.1}")),
        e.kind.to_string(),
        optional(e.true_link),
        e.median_error
            .map_or(String::new(), |m| format!("{:.1}", 1e3 * m)),
        e.nature.map_or("", Nature::as_str).to_string(),
        e.true_nature.map_or("", Nature::as_str).to_string(),
    ]
}

/// The summary table as CSV: one row per episode of each file.
pub fn csv(files: &[(String, Vec<Episode>)]) -> String {
    let mut out = format!("{FILE_COLUMN},{}\n", LOG_COLUMNS.join(","));
    for (file, episodes) in files {
        for (i, e) in episodes.iter().enumerate() {
            let _ = writeln!(out, "{},{}", csv_field(file), fields(i + 1, e).join(","));
        }
    }
    out
}

/// One log's episode table as CSV under [`LOG_COLUMNS`] (no field needs quoting: numbers and plain words).
pub fn log_table(episodes: &[Episode]) -> String {
    let mut out = LOG_COLUMNS.join(",") + "\n";
    for (i, e) in episodes.iter().enumerate() {
        let _ = writeln!(out, "{}", fields(i + 1, e).join(","));
    }
    out
}

/// The episode table stored in the output at `path` (an MCAP file, or a rosbag2 bag folder), as rows of
/// fields under [`LOG_COLUMNS`]: `Err` when it cannot be read or holds no table (not an output of
/// `contactid estimate`).
pub fn stored_table(path: &Path) -> Result<Vec<Vec<String>>, Error> {
    let file = match path.is_dir() {
        true => bag_storage(path)?,
        false => path.to_path_buf(),
    };
    let bytes = McapBytes::open(&file).map_err(|source| Error::Read {
        path: file.clone(),
        source,
    })?;
    let mut table = None;
    crate::mcap_file::for_each_record(bytes, |record| {
        if let mcap::records::Record::Metadata(m) = record
            && m.name == EPISODES_METADATA
        {
            table = m.metadata.get(EPISODES_KEY).cloned();
        }
    })
    .map_err(|source| Error::Mcap {
        input: file.display().to_string(),
        source,
    })?;
    match table {
        Some(table) => parse_log_table(&file, &table),
        None => Err(Error::NoEpisodeTable(file)),
    }
}

/// The one MCAP storage file of a rosbag2 bag folder.
fn bag_storage(bag: &Path) -> Result<PathBuf, Error> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(bag)
        .map_err(|source| Error::Read {
            path: bag.to_path_buf(),
            source,
        })?
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    match (files.pop(), files.is_empty()) {
        (Some(file), true) => Ok(file),
        _ => Err(Error::NotABag(bag.to_path_buf())),
    }
}

/// Rows of a table written by [`log_table`], stored in `file`.
fn parse_log_table(file: &Path, table: &str) -> Result<Vec<Vec<String>>, Error> {
    let mut lines = table.lines();
    if lines.next() != Some(LOG_COLUMNS.join(",").as_str()) {
        return Err(Error::EpisodeColumns {
            file: file.to_path_buf(),
        });
    }
    lines
        .map(|line| {
            let row: Vec<String> = line.split(',').map(str::to_string).collect();
            match row.len() == LOG_COLUMNS.len() {
                true => Ok(row),
                false => Err(Error::EpisodeRow {
                    file: file.to_path_buf(),
                    fields: row.len(),
                    line: line.to_string(),
                }),
            }
        })
        .collect()
}

/// `s` quoted when it holds a comma, quote or line break (RFC 4180).
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(ms: u64, kind: Kind, link: Option<usize>, force: f64) -> Outcome {
        Outcome {
            time: ms * 1_000_000,
            kind,
            link,
            force: link.map(|_| force),
            true_link: link.map(|_| 6),
            error: link.map(|_| ms as f64 * 1e-3),
            contact_age: None,
            true_nature: link.map(|_| Nature::Hard),
            true_force: None,
            nature: (ms == 2).then_some(Nature::Soft),
            mode: None,
        }
    }

    #[test]
    fn runs_closer_than_the_gap_are_one_episode() {
        let none = |ms| at(ms, Kind::NoContact, None, 0.0);
        let outcomes = [
            none(0),
            at(1, Kind::Unique, Some(6), 10.0),
            at(2, Kind::Unique, Some(6), 30.0),
            none(3),
            at(4, Kind::Multiple, Some(5), 20.0),
            at(5, Kind::Unique, Some(6), 25.0),
            none(6),
            none(200),
            at(300, Kind::PlanePencil, None, 0.0),
            none(301),
        ];
        let episodes = |outcomes: &[Outcome], gap| {
            let mut finder = EpisodeFinder::new(gap);
            outcomes.iter().for_each(|o| finder.push(o));
            finder.finish()
        };
        let found = episodes(&outcomes, 50_000_000);
        assert_eq!(found.len(), 2);
        let first = &found[0];
        assert_eq!(
            (first.start, first.end, first.samples),
            (1_000_000, 5_000_000, 4)
        );
        assert_eq!(
            (first.link, first.kind, first.true_link),
            (Some(6), "unique", Some(6))
        );
        assert_eq!(first.peak_force, Some(30.0));
        let median = first.median_error.unwrap();
        assert!((median / 4e-3 - 1.0).abs() < 8.5e-5, "{median}");
        let second = &found[1];
        assert_eq!(
            (second.samples, second.link, second.kind),
            (1, None, "plane_pencil")
        );
        assert_eq!(second.median_error, None);
        // Without merging, the dip at 3 ms splits the first episode.
        assert_eq!(episodes(&outcomes, 1_000_000).len(), 3);
        assert!(episodes(&[none(0), none(1)], 10).is_empty());

        let table = csv(&[("a,b.mcap".into(), found.clone())]);
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(lines.len(), 3);
        assert_eq!(
            lines[1],
            "\"a,b.mcap\",1,0.001,0.005,4,6,30.0,unique,6,4.0,soft,hard"
        );
        assert_eq!(lines[2], "\"a,b.mcap\",2,0.300,0.300,1,,,plane_pencil,,,,");

        // The table an output stores: the same fields without the file, read back as written.
        let file = Path::new("out.mcap");
        let stored = parse_log_table(file, &log_table(&found)).unwrap();
        let expected: Vec<Vec<String>> =
            (0..2).map(|i| fields(i + 1, &found[i]).to_vec()).collect();
        assert_eq!(stored, expected);
        let summary_row = lines[1].strip_prefix("\"a,b.mcap\",").unwrap();
        assert_eq!(summary_row.split(',').collect::<Vec<_>>(), stored[0]);
        assert!(matches!(
            parse_log_table(file, "file,episode\n"),
            Err(Error::EpisodeColumns { .. })
        ));
        let short = parse_log_table(file, &(LOG_COLUMNS.join(",") + "\n1,2\n")).unwrap_err();
        assert_eq!(
            short.to_string(),
            "out.mcap: contactid.episodes: a row of 2 fields: 1,2"
        );
    }
}
