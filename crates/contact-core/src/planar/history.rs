//! The estimation history of Hypothesis 4 (§3.4.1, Algorithm 8): the last two estimates, and what they
//! predict for the current sample.
//!
//! A grasped contact stays where it is on the link, and a sliding one moves slowly, so the history is kept in
//! the frame of the link that was touched: the two-sample prediction for time t_c is
//!
//! ```text
//! s* = 2 s_{t−Δt} − s_{t−2Δt}   (both on the same link, in its frame),   p* = O_k + R(θ_k) s*  at q(t_c),
//! ```
//!
//! which follows the link through a singular configuration and is exact for a contact moving uniformly along
//! the surface. With one sample, or two on different links, the prediction is the last point. The force is
//! extrapolated the same way in the base frame. The set of the current sample then constrains the
//! prediction: the estimate is the member of the set nearest p* (see `resolution`).

use nalgebra::{Point2, Vector2};

use super::arm::LinkFrame;

/// One past estimate: the link (from 1), the point in that link's frame and the force in the base frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Sample {
    pub link: usize,
    pub local: Point2<f64>,
    pub force: Vector2<f64>,
}

/// The last two estimates, newest last.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct History {
    older: Option<Sample>,
    newer: Option<Sample>,
}

/// What the history predicts at the current configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Prediction {
    /// The last estimate's point, carried by its link to the current configuration: Algorithm 8's target for
    /// a rank-3 link.
    pub last: Point2<f64>,
    /// The two-sample prediction p*: the target for a rank-deficient link.
    pub point: Point2<f64>,
    pub force: Vector2<f64>,
}

impl History {
    pub fn push(&mut self, sample: Sample) {
        self.older = self.newer.replace(sample);
    }

    /// Whether there is no past estimate.
    pub fn is_empty(&self) -> bool {
        self.newer.is_none()
    }

    /// Forgets the interaction: there is none any more (Algorithm 6's history is deleted when the force is
    /// released).
    pub fn clear(&mut self) {
        *self = Self::default();
    }

    /// The prediction with `frames` the link frames of the current configuration, `None` without history.
    pub fn predict(&self, frames: &[LinkFrame]) -> Option<Prediction> {
        let newer = self.newer?;
        let frame = frames.get(newer.link.checked_sub(1)?)?;
        let last = frame.to_world(&newer.local);
        let (local, force) = match self.older {
            Some(older) if older.link == newer.link => (
                Point2::from(2.0 * newer.local.coords - older.local.coords),
                2.0 * newer.force - older.force,
            ),
            _ => (newer.local, newer.force),
        };
        Some(Prediction {
            last,
            point: frame.to_world(&local),
            force,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A contact moving uniformly on a link is predicted exactly, in whatever pose the link now is.
    #[test]
    fn uniform_motion_on_a_link_is_predicted_exactly() {
        let mut history = History::default();
        for x in [0.1, 0.2] {
            history.push(Sample {
                link: 1,
                local: Point2::new(x, 0.05),
                force: Vector2::new(0.0, x),
            });
        }
        let frame = LinkFrame {
            origin: Point2::new(1.0, 2.0),
            cos: 0.0,
            sin: 1.0,
        };
        let prediction = history.predict(&[frame]).unwrap();
        assert!((prediction.point - Point2::new(1.0 - 0.05, 2.3)).norm() < 1e-15);
        assert!((prediction.last - Point2::new(1.0 - 0.05, 2.2)).norm() < 1e-15);
        assert!((prediction.force - Vector2::new(0.0, 0.3)).norm() < 1e-15);
        history.clear();
        assert_eq!(history.predict(&[frame]), None);
    }
}
