//! A time series estimated on all cores with the results of one pass: the series is cut where no contact
//! is felt, and the pieces are estimated apart.
//!
//! A call that detects no contact clears the estimator's history and track
//! ([`Estimator::ends_contact`]), so every estimate after it depends on the rows from it on only: a fresh
//! estimator started there gives exactly what the estimator of one pass gives. The first piece continues the
//! caller's estimator (its history and track before the series), and the estimator of the last piece
//! becomes the caller's afterwards, so the caller goes on as if it had estimated every row itself.

use std::ops::Range;

use rayon::prelude::*;

use crate::batch::BatchError;
use crate::error::EstimateError;
use crate::estimate::Estimate;
use crate::estimator::Estimator;

/// Rows a piece holds at least before it is cut at the next row without contact, unless told otherwise:
/// enough to amortise a fresh estimator (a quarter megabyte of workspace). A long contact makes a longer
/// piece.
pub const PIECE_ROWS: usize = 2048;

/// The pieces of a series whose row i is `ends[i]` ([`Estimator::ends_contact`]): each starts at a row
/// without contact once the piece before holds `piece_rows` rows (at least one), `open` of them from
/// before these rows. Returns the pieces, in order and covering every row (the first empty when the first
/// row cuts; the last left open), and the rows of the last one afterwards, `open` for the next call.
pub fn contact_pieces(ends: &[bool], open: usize, piece_rows: usize) -> (Vec<Range<usize>>, usize) {
    let mut open = open;
    let mut pieces = Vec::new();
    let mut start = 0;
    for (i, &ends) in ends.iter().enumerate() {
        if ends && open >= piece_rows.max(1) {
            pieces.push(start..i);
            start = i;
            open = 0;
        }
        open += 1;
    }
    pieces.push(start..ends.len());
    (pieces, open)
}

/// Estimates the rows of `q` and `tau_ext` (row-major, n values per row) in order, as `estimator` would
/// one call after another, on all cores, in pieces of at least `piece_rows` rows ([`PIECE_ROWS`]); keeps of
/// each row what `summarise` extracts. Stops after the first row with bad input, whose entry is its error,
/// as one pass that stops there would; `estimator` is left as that pass leaves it.
pub fn estimate_series_map<'m, T: Send>(
    estimator: &mut Estimator<'m>,
    q: &[f64],
    tau_ext: &[f64],
    piece_rows: usize,
    summarise: impl Fn(&Estimator<'m>, &Estimate) -> T + Sync,
) -> Result<Vec<Result<T, EstimateError>>, BatchError> {
    let n = estimator.model().n_joints();
    if n == 0 || q.len() != tau_ext.len() || !q.len().is_multiple_of(n) {
        return Err(BatchError::Shape {
            q_len: q.len(),
            tau_len: tau_ext.len(),
            n,
        });
    }
    let rows = q.len() / n;
    let row = |i: usize| (&q[i * n..(i + 1) * n], &tau_ext[i * n..(i + 1) * n]);
    // The rows up to the first bad one (included: its error is the last entry).
    let checked: Vec<Result<bool, EstimateError>> = (0..rows)
        .into_par_iter()
        .map(|i| {
            let (q, tau) = row(i);
            estimator
                .validate(q, tau)
                .map(|()| estimator.ends_contact(q, tau))
        })
        .collect();
    let bad = checked.iter().position(Result::is_err);
    let good = bad.unwrap_or(rows);
    let ends: Vec<bool> = checked[..good]
        .iter()
        .map(|r| matches!(r, Ok(true)))
        .collect();
    let (pieces, _) = contact_pieces(&ends, 0, piece_rows);
    let model = estimator.model();
    let config = estimator.config().clone();
    let run =
        |estimator: &mut Estimator<'m>, piece: &Range<usize>| -> Vec<Result<T, EstimateError>> {
            piece
                .clone()
                .map(|i| {
                    let (q, tau) = row(i);
                    estimator.estimate(q, tau)?;
                    Ok(summarise(estimator, estimator.last_estimate()))
                })
                .collect()
        };
    let Some((first, rest)) = pieces.split_first() else {
        return Ok(Vec::new());
    };
    let last = rest.len();
    let (mut results, later) = rayon::join(
        || run(estimator, first),
        || {
            rest.par_iter()
                .enumerate()
                .map(|(j, piece)| {
                    // Boxed: a quarter megabyte of workspace is too much to move on a thread's stack.
                    let mut fresh = Box::new(Estimator::new(model, config.clone())?);
                    let rows = run(&mut fresh, piece);
                    Ok((rows, (j + 1 == last).then_some(fresh)))
                })
                .collect::<Result<Vec<_>, BatchError>>()
        },
    );
    for (rows, final_estimator) in later? {
        results.extend(rows);
        if let Some(final_estimator) = final_estimator {
            *estimator = *final_estimator;
        }
    }
    if let Some(Err(e)) = bad.map(|i| &checked[i]) {
        // The bad row's call fails and changes nothing: the pass stops there.
        results.push(Err(*e));
    }
    Ok(results)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::RobotModel;
    use crate::tracking_evaluation::{TrackingProtocol, push_series};

    #[test]
    fn pieces_start_where_no_contact_is_felt_once_long_enough() {
        let ends = [true, false, false, true, true, false, true, false];
        let (pieces, open) = contact_pieces(&ends, 0, 2);
        assert_eq!(pieces, vec![0..3, 3..6, 6..8]);
        assert_eq!(open, 2);
        // Rows carried in count towards the first piece; a cut at row 0 leaves it empty.
        let (pieces, _) = contact_pieces(&ends, 5, 2);
        assert_eq!(pieces, vec![0..0, 0..3, 3..6, 6..8]);
        let (pieces, open) = contact_pieces(&[], 3, 2);
        assert_eq!(
            (pieces.len(), pieces.first().cloned(), open),
            (1, Some(0..0), 3)
        );
    }

    /// Pushes of 1 s with quiet gaps between them: the series is cut into several pieces, and every row's
    /// estimate — the selection, the tracked contact and the kind — equals one pass's, as does the
    /// estimator's state after the series (the next call's estimate), starting from a state carried in.
    #[test]
    fn a_series_on_all_cores_equals_one_pass() {
        let truth = RobotModel::iiwa14().expect("bundled model");
        let model = RobotModel::iiwa14_2k().expect("bundled model");
        let protocol = TrackingProtocol {
            contacts_per_link: 1,
            seeds: vec![2],
            ..TrackingProtocol::default()
        };
        let series = push_series(&truth, &protocol);
        let quiet = (vec![0.0; 7], vec![0.0; 7]);
        let mut rows: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
        for push in &series {
            if !rows.is_empty() {
                rows.extend(std::iter::repeat_n(quiet.clone(), 10));
            }
            rows.extend(push.iter().cloned());
        }
        // The series ends in the middle of the last push; its next sample is the call after the series.
        let last_push = series.last().map_or(0, Vec::len);
        rows.truncate(rows.len() - last_push / 2);
        let after = series.last().expect("pushes")[last_push / 2].clone();
        let (carried_in, rows) = rows.split_at(300);
        let (q, tau): (Vec<f64>, Vec<f64>) = rows
            .iter()
            .flat_map(|(q, t)| q.iter().copied().zip(t.iter().copied()))
            .unzip();
        let config = crate::presets::iiwa::config();
        let piece_rows = 500;
        let pieces = {
            let probe = Estimator::new(&model, config.clone()).unwrap();
            let ends: Vec<bool> = rows.iter().map(|(q, t)| probe.ends_contact(q, t)).collect();
            contact_pieces(&ends, 0, piece_rows).0.len()
        };
        assert!(pieces >= 4, "{pieces} pieces");
        let summary = |_: &Estimator<'_>, estimate: &Estimate| {
            (
                estimate.kind(),
                estimate.selected().map(|c| (c.link, c.point, c.force)),
                estimate.tracked().map(|h| (h.link, h.point, h.probability)),
            )
        };
        let mut one_pass = Estimator::new(&model, config.clone()).unwrap();
        let mut parallel = Estimator::new(&model, config).unwrap();
        for (q, t) in carried_in {
            one_pass.estimate(q, t).unwrap();
            parallel.estimate(q, t).unwrap();
        }
        let expected: Vec<_> = rows
            .iter()
            .map(|(q, t)| {
                one_pass.estimate(q, t).unwrap();
                summary(&one_pass, one_pass.last_estimate())
            })
            .collect();
        let got = estimate_series_map(&mut parallel, &q, &tau, piece_rows, summary).unwrap();
        assert_eq!(got.len(), expected.len());
        for (i, (got, expected)) in got.iter().zip(&expected).enumerate() {
            assert_eq!(got.as_ref().ok(), Some(expected), "row {i}");
        }
        let next = |e: &mut Estimator<'_>| {
            e.estimate(&after.0, &after.1).unwrap();
            summary(e, e.last_estimate())
        };
        let after_pass = next(&mut one_pass);
        assert!(after_pass.2.is_some(), "the last push is tracked");
        assert_eq!(next(&mut parallel), after_pass);
    }

    #[test]
    fn a_series_stops_at_its_first_bad_row() {
        let model = RobotModel::iiwa14_2k().expect("bundled model");
        let mut estimator = Estimator::new(&model, crate::presets::iiwa::config()).unwrap();
        let mut tau = vec![0.0; 7 * 5];
        tau[7 * 2 + 3] = f64::NAN;
        let got =
            estimate_series_map(&mut estimator, &[0.0; 7 * 5], &tau, 1, |_, e| e.kind()).unwrap();
        assert_eq!(got.len(), 3);
        assert!(got[..2].iter().all(Result::is_ok));
        assert!(matches!(
            got[2],
            Err(EstimateError::TauNotFinite { index: 3, .. })
        ));
    }
}
