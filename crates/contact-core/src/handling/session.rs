//! The handler run over a stream of estimates, as a controller or a log replay runs it: one call per
//! sample, in time order.
//!
//! Per sample at time t, with what was read of its estimate ([`Sensed`]) and its external torques τ_ext:
//! 1. the contact's nature: the [`NatureClassifier`]'s verdict on τ_ext (the network on the first W samples
//!    of the contact), or, when the caller knows it, the given nature while a contact is felt;
//! 2. the force limit's clock: t_over, the last time the force [`Sensed::force`] exceeded
//!    [`HandlerConfig::force_limit`](super::HandlerConfig::force_limit);
//! 3. an operator standing by acknowledges once t − t_over ≥ [`OPERATOR_WAITS`] (the force has stayed under
//!    the limit that long), so that an emergency stop ends and later contacts are handled too;
//! 4. one [`Handler`] step on these ([`Context`]), whose [`Reaction`] is returned.
//!
//! Allocation-free per sample, as the handler and the classifier are.

use super::{Context, Handler, Intent, Nature, NatureClassifier, Reaction, Sensed};

/// How long an operator standing by waits with the force under the limit before acknowledging an
/// emergency stop \[s\].
pub const OPERATOR_WAITS: f64 = 0.5;

/// Where a session's Soft/Hard verdict comes from.
#[derive(Clone, Debug)]
pub enum NatureSource {
    /// The caller knows it: every contact is of this nature, from the first sample it is felt.
    Given(Nature),
    /// The Soft/Hard network classifies each contact from its external torques (boxed: the classifier is
    /// large beside a nature, and a session is built once and stepped in place).
    Classified(Box<NatureClassifier>),
}

/// The interaction handler over a stream of samples: the nature of each contact, the operator's
/// acknowledgements and the handler's step, for one robot program segment's intent.
#[derive(Clone, Debug)]
pub struct HandlerSession {
    handler: Handler,
    intent: Intent,
    nature: NatureSource,
    operator_clears: bool,
    /// t_over: when the force was last over the handler's limit \[s\] (−∞ before).
    last_over_limit: f64,
}

impl HandlerSession {
    /// A session of `handler` for contacts the program declares `intent`, their nature from `nature`;
    /// with `operator_clears`, an operator acknowledges every emergency stop once the force has stayed
    /// under the limit for [`OPERATOR_WAITS`] (without, the first stop lasts to the end).
    pub fn new(
        handler: Handler,
        intent: Intent,
        nature: NatureSource,
        operator_clears: bool,
    ) -> Self {
        Self {
            handler,
            intent,
            nature,
            operator_clears,
            last_over_limit: f64::NEG_INFINITY,
        }
    }

    /// One sample at `time` \[s\]: `sensed` of its estimate and its external torques `tau_ext` \[N·m\],
    /// which passed the estimator's checks (a sample the estimator rejects is not stepped). The handler's
    /// reaction; its classes are in [`Handler::last_step`].
    pub fn step(&mut self, time: f64, sensed: &Sensed, tau_ext: &[f64]) -> Reaction {
        let nature = match &mut self.nature {
            // Torques the estimator accepted have the network's joints and are finite, so the classifier
            // has no error to give; torques it would refuse give no verdict.
            NatureSource::Classified(classifier) => classifier.update(tau_ext).ok().flatten(),
            NatureSource::Given(nature) => Some(*nature).filter(|_| sensed.detected),
        };
        if sensed.force > self.handler.config().force_limit {
            self.last_over_limit = time;
        }
        let context = Context {
            time,
            intent: self.intent,
            nature,
            operator_clear: self.operator_clears && time - self.last_over_limit >= OPERATOR_WAITS,
            contact_operation: false,
        };
        self.handler.step_sensed(sensed, &context)
    }

    /// The handler: its machine, state, thresholds and last step.
    pub fn handler(&self) -> &Handler {
        &self.handler
    }

    /// The Soft/Hard network's classifier (`None` when the nature is given).
    pub fn classifier(&self) -> Option<&NatureClassifier> {
        match &self.nature {
            NatureSource::Classified(classifier) => Some(classifier.as_ref()),
            NatureSource::Given(_) => None,
        }
    }

    /// P(hard) of the current contact, once the classifier has decided (`None` before, and when the
    /// nature is given).
    pub fn probability_hard(&self) -> Option<f64> {
        self.classifier()
            .and_then(NatureClassifier::probability_hard)
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Point3;

    use super::*;
    use crate::handling::{HandlerConfig, Mode, StateMachine};

    const DT: f64 = 1e-3;

    fn session(nature: Nature, operator_clears: bool) -> HandlerSession {
        let handler = Handler::new(StateMachine::thesis(), HandlerConfig::iiwa());
        HandlerSession::new(
            handler,
            Intent::Accidental,
            NatureSource::Given(nature),
            operator_clears,
        )
    }

    fn felt(force: f64) -> Sensed {
        Sensed {
            detected: true,
            link: Some(4),
            point: Some(Point3::new(0.3, 0.0, 0.7)),
            force,
        }
    }

    /// Steps `session` from `start` for `seconds` on `sensed`; the mode of every step.
    fn steps(session: &mut HandlerSession, start: f64, seconds: f64, sensed: Sensed) -> Vec<Mode> {
        let count = (seconds / DT).round() as usize;
        (0..count)
            .map(|i| session.step(start + i as f64 * DT, &sensed, &[0.0; 7]).mode)
            .collect()
    }

    /// A given nature is the contact's from the first step it is felt; nothing is classified while
    /// nothing is felt.
    #[test]
    fn a_given_nature_classifies_a_felt_contact_only() {
        let mut session = session(Nature::Hard, false);
        steps(&mut session, 0.0, 0.1, Sensed::default());
        let classes = session.handler().last_step().map(|s| s.classes);
        assert_eq!(classes.and_then(|c| c.nature), None);
        steps(&mut session, 0.1, 0.05, felt(20.0));
        let classes = session.handler().last_step().map(|s| s.classes);
        assert_eq!(classes.and_then(|c| c.nature), Some(Nature::Hard));
        assert_eq!(session.probability_hard(), None);
        assert!(session.classifier().is_none());
    }

    /// Over the limit the robot stops; the operator standing by acknowledges once the force has stayed
    /// under the limit for OPERATOR_WAITS, not before; without an operator the stop lasts.
    #[test]
    fn an_operator_clears_a_stop_once_the_force_stayed_under_the_limit() {
        for operator_clears in [true, false] {
            let mut session = session(Nature::Soft, operator_clears);
            steps(&mut session, 0.0, 0.1, Sensed::default());
            let over = steps(&mut session, 0.1, 0.05, felt(200.0));
            assert_eq!(over.last(), Some(&Mode::EmergencyStop));
            let last_over = 0.1 + 0.049;
            let after = steps(&mut session, 0.15, 1.0, Sensed::default());
            let cleared = after.iter().position(|&m| m != Mode::EmergencyStop);
            match operator_clears {
                true => {
                    let at = 0.15 + cleared.expect("cleared") as f64 * DT;
                    assert!(at - last_over >= OPERATOR_WAITS, "cleared at {at} s");
                    assert!(
                        at - last_over < OPERATOR_WAITS + 2.0 * DT,
                        "cleared at {at} s"
                    );
                }
                false => assert_eq!(cleared, None),
            }
        }
    }

    /// A force back over the limit restarts the operator's wait.
    #[test]
    fn a_force_over_the_limit_again_restarts_the_wait() {
        let mut session = session(Nature::Soft, true);
        steps(&mut session, 0.0, 0.05, felt(200.0));
        steps(&mut session, 0.05, 0.4, felt(100.0));
        steps(&mut session, 0.45, 0.01, felt(200.0));
        let after = steps(&mut session, 0.46, 0.45, felt(100.0));
        assert!(after.iter().all(|&m| m == Mode::EmergencyStop));
    }
}
