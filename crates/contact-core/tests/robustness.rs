//! Arbitrary input never panics: it yields a typed error or a well-formed estimate.

mod common;

use common::planar::{MU, bar_arm};
use contact_core::planar::{PlanarConfig, PlanarEstimator};
use contact_core::{Config, EstimateError, Estimator, Kind, Method};
use proptest::prelude::*;

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -5.0f64..5.0,
        2 => -500.0f64..500.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(0.0),
        1 => Just(1e300),
        1 => Just(-1e300),
        1 => any::<f64>(),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn any_input_gives_error_or_estimate(
        q in prop::collection::vec(any_f64(), 0..10),
        tau in prop::collection::vec(any_f64(), 0..10),
    ) {
        let model = common::iiwa_2k();
        for method in Method::ALL {
            let mut estimator = Estimator::new(model, Config { method, ..contact_core::presets::iiwa::config() }).unwrap();
            match estimator.estimate(&q, &tau) {
                Ok(e) => {
                    prop_assert_eq!(q.len(), 7);
                    prop_assert!(e.candidates().len() <= contact_core::MAX_CANDIDATES);
                    for c in e.candidates() {
                        prop_assert!(c.point.coords.iter().chain(c.force.iter()).all(|v| v.is_finite()));
                        prop_assert!((1..=7).contains(&c.link));
                    }
                    for seg in e.segments() {
                        prop_assert!([seg.a, seg.b].iter().all(|p| p.coords.iter().all(|v| v.is_finite())));
                    }
                    if e.kind() == Kind::NoContact {
                        prop_assert!(e.candidates().is_empty());
                    }
                }
                Err(EstimateError::QLength { got, .. }) => prop_assert_ne!(got, 7),
                Err(EstimateError::TauLength { got, .. }) => prop_assert_ne!(got, 7),
                Err(EstimateError::QNotFinite { index, .. }) => prop_assert!(!q[index].is_finite()),
                Err(EstimateError::TauNotFinite { index, .. }) => prop_assert!(!tau[index].is_finite()),
                Err(EstimateError::JointLimit { index, value, lower, upper }) => {
                    prop_assert!(value < lower || value > upper);
                    prop_assert_eq!(q[index], value);
                }
            }
        }
    }

    #[test]
    fn all_zero_torques_are_no_contact(q in prop::collection::vec(-2.0f64..2.0, 7)) {
        let model = common::iiwa_2k();
        let mut estimator = Estimator::new(model, contact_core::presets::iiwa::config()).unwrap();
        let e = estimator.estimate(&q, &[0.0; 7]).unwrap();
        prop_assert_eq!(e.kind(), Kind::NoContact);
    }
}

#[test]
fn invalid_configs_are_rejected() {
    let model = common::iiwa_2k();
    for config in [
        Config {
            torque_sigma: vec![0.1; 6],
            ..contact_core::presets::iiwa::config()
        },
        Config {
            torque_sigma: vec![0.0; 7],
            ..contact_core::presets::iiwa::config()
        },
        Config {
            friction: f64::NAN,
            ..contact_core::presets::iiwa::config()
        },
        Config {
            friction: -1.0,
            ..contact_core::presets::iiwa::config()
        },
        Config {
            refine_tolerance: 0.0,
            ..contact_core::presets::iiwa::config()
        },
    ] {
        assert!(Estimator::new(model, config).is_err());
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, ..ProptestConfig::default() })]

    /// Any input gives a typed error or a well-formed estimate, never a panic; the history carries on.
    #[test]
    fn planar_any_input_gives_error_or_estimate(
        q in prop::collection::vec(any_f64(), 0..7),
        tau in prop::collection::vec(any_f64(), 0..7),
        noisy in any::<bool>(),
    ) {
        let arm = bar_arm();
        let config = if noisy { PlanarConfig::new(MU).unwrap().with_torque_sigma(0.5).unwrap() } else { PlanarConfig::default() };
        let mut estimator = PlanarEstimator::new(&arm, config);
        for _ in 0..3 {
            match estimator.estimate(&q, &tau) {
                Ok(e) => {
                    prop_assert!(q.len() == 4 && tau.len() == 4);
                    prop_assert!(q.iter().chain(&tau).all(|v| v.is_finite()));
                    if let Some((k_min, k_max)) = e.links {
                        prop_assert!(1 <= k_min && k_min <= k_max && k_max <= 4);
                    }
                    if let Some(c) = e.contact {
                        prop_assert!((1..=4).contains(&c.link) && (1..=3).contains(&c.rank));
                    }
                    prop_assert!(estimator.candidates().iter().all(|c| (1..=4).contains(&c.link)));
                }
                Err(EstimateError::QLength { expected: 4, got }) => prop_assert_eq!(got, q.len()),
                Err(EstimateError::TauLength { expected: 4, got }) => {
                    prop_assert_eq!(q.len(), 4);
                    prop_assert_eq!(got, tau.len());
                }
                Err(EstimateError::QNotFinite { index, .. }) => prop_assert!(!q[index].is_finite()),
                Err(EstimateError::TauNotFinite { index, .. }) => prop_assert!(!tau[index].is_finite()),
                Err(e) => prop_assert!(false, "unexpected {e:?}"),
            }
        }
    }
}
