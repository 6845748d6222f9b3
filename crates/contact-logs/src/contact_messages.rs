//! The messages `contactid estimate` writes per sample: `/contact/estimate` (JSON, the whole estimate),
//! `/contact/wrench` (`geometry_msgs/msg/WrenchStamped`, CDR), `/contact/scene` (`foxglove.SceneUpdate`,
//! JSON: the force arrow and the candidate set drawn in the robot's base frame, so the result opens in
//! Foxglove next to the robot), `/tf` (`tf2_msgs/msg/TFMessage`, CDR: the link frames the scene is drawn
//! against) and, with `--handle`, `/contact/mode` (JSON: the handler's state and reaction).

use contact_core::handling::{Classes, Duration, Intent, Location, Nature, Reaction};
use contact_core::{Candidate, Estimate, FaceMember, Hypothesis, Kinematics, Reported, RobotModel};
use nalgebra::{Point3, UnitQuaternion, Vector3};
use serde::Serialize;

use crate::ros_messages::{
    self, Header, Quaternion, TfMessage, Time, Transform, TransformStamped, Wrench, WrenchStamped,
};

/// The JSON schema of `/contact/estimate` messages.
pub const ESTIMATE_SCHEMA: &str = r##"{"type":"object","title":"contactid.Estimate","description":"One contact estimate (thesis ch. 4); points in the robot's base frame [m], forces [N]","properties":{"time":{"type":"number","description":"log time [s]"},"kind":{"type":"string","enum":["no_contact","unique","multiple","no_intersection","plane_pencil","ambiguous_force","surface_region","unidentifiable"]},"k_range":{"type":["array","null"],"items":{"type":"integer"},"description":"links that can hold the contact, [k_min, k_max]"},"selected":{"oneOf":[{"type":"null"},{"$ref":"#/$defs/candidate"},{"$ref":"#/$defs/hypothesis"}],"description":"the contact acted on: the tracked one while the tracker runs (a hypothesis), else the single sample's selection"},"single_sample":{"oneOf":[{"type":"null"},{"$ref":"#/$defs/candidate"}],"description":"the most probable candidate of this sample alone; null where the tracker alone followed a settled contact"},"held":{"oneOf":[{"type":"null"},{"$ref":"#/$defs/candidate"}],"description":"Algorithm 16: the earlier contact whose torques were subtracted"},"candidates":{"type":"array","items":{"$ref":"#/$defs/candidate"}},"segment_count":{"type":"integer","description":"segments of a pencil or ambiguous-force set"},"segments":{"description":"the segments themselves, with --full-sets","type":"array","items":{"type":"object","properties":{"link":{"type":"integer"},"a":{"$ref":"#/$defs/vector"},"b":{"$ref":"#/$defs/vector"},"force_a":{"$ref":"#/$defs/vector"},"force_b":{"$ref":"#/$defs/vector"},"rank_deficiency":{"type":"integer"}}}},"face_count":{"type":"integer","description":"faces of the reported set (the chi-square-thick set of the enhanced method)"},"dropped":{"type":"integer","description":"members beyond the fixed capacity"},"truncated":{"type":"boolean","description":"the work budget cut the reported set short"},"tracked":{"oneOf":[{"type":"null"},{"$ref":"#/$defs/hypothesis"}],"description":"the contact tracker's most probable hypothesis: a contact holding its point on the link since its onset, fused over every call since"},"hypotheses":{"type":"array","items":{"$ref":"#/$defs/hypothesis"},"description":"the tracker's hypotheses of probability at least 0.001, most probable first"}},"required":["time","kind","selected","candidates","segment_count","face_count"],"$defs":{"vector":{"type":"array","items":{"type":"number"},"minItems":3,"maxItems":3},"candidate":{"type":"object","properties":{"link":{"type":"integer","description":"1-based link index k"},"point":{"$ref":"#/$defs/vector"},"force":{"$ref":"#/$defs/vector"},"residual":{"type":"number","description":"Σ-weighted squared torque residual"},"origin":{"type":"string"},"approximate":{"type":"boolean"},"probability":{"type":"number","description":"posterior probability that the contact lies within about 1 cm of this point on its link"}}},"hypothesis":{"type":"object","properties":{"link":{"type":"integer","description":"1-based link index k"},"point":{"$ref":"#/$defs/vector"},"force":{"$ref":"#/$defs/vector"},"probability":{"type":"number","description":"posterior probability among the tracker's hypotheses"},"age":{"type":"integer","description":"calls since the hypothesis was born"},"point_sd":{"type":"number","description":"√trace of the point covariance [m]"}}}}}"##;

/// The JSON schema of `/contact/scene`: Foxglove's official `foxglove.SceneUpdate` (MIT, see
/// `schemas/foxglove/SOURCE.md`), which every scene message must validate against.
pub const SCENE_SCHEMA: &str = include_str!("../schemas/foxglove/SceneUpdate.json");

#[derive(Serialize)]
struct CandidateMessage {
    link: usize,
    point: [f64; 3],
    force: [f64; 3],
    residual: f64,
    origin: &'static str,
    approximate: bool,
    probability: f64,
}

impl From<&Candidate> for CandidateMessage {
    fn from(c: &Candidate) -> Self {
        Self {
            link: c.link,
            point: c.point.coords.into(),
            force: c.force.into(),
            residual: c.residual,
            origin: c.origin.as_str(),
            approximate: c.approximate,
            probability: c.probability,
        }
    }
}

#[derive(Serialize)]
struct HypothesisMessage {
    link: usize,
    point: [f64; 3],
    force: [f64; 3],
    probability: f64,
    age: usize,
    point_sd: f64,
}

impl From<&Hypothesis> for HypothesisMessage {
    fn from(h: &Hypothesis) -> Self {
        Self {
            link: h.link,
            point: h.point.coords.into(),
            force: h.force.into(),
            probability: h.probability,
            age: h.age,
            point_sd: h
                .covariance
                .fixed_view::<3, 3>(3, 3)
                .trace()
                .max(0.0)
                .sqrt(),
        }
    }
}

#[derive(Serialize)]
struct SegmentMessage {
    link: usize,
    a: [f64; 3],
    b: [f64; 3],
    force_a: [f64; 3],
    force_b: [f64; 3],
    rank_deficiency: usize,
}

/// `selected`: the tracked contact, or the single sample's selection without tracking.
#[derive(Serialize)]
#[serde(untagged)]
enum Selected {
    Tracked(HypothesisMessage),
    SingleSample(CandidateMessage),
}

#[derive(Serialize)]
struct EstimateMessage {
    time: f64,
    kind: &'static str,
    k_range: Option<[usize; 2]>,
    selected: Option<Selected>,
    single_sample: Option<CandidateMessage>,
    held: Option<CandidateMessage>,
    candidates: Vec<CandidateMessage>,
    segment_count: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    segments: Option<Vec<SegmentMessage>>,
    face_count: usize,
    dropped: usize,
    truncated: bool,
    tracked: Option<HypothesisMessage>,
    hypotheses: Vec<HypothesisMessage>,
}

/// Probability below which a candidate is left out of `/contact/estimate` (unless `--full-sets`).
const MIN_LISTED: f64 = 1e-3;

/// `/contact/estimate` at log time `time` [ns]: kind, selection, the candidate points of probability at
/// least [`MIN_LISTED`] (every one with `full_sets`), the tracked contact and the tracker's hypotheses of
/// that probability, and the sizes of a segment or face set — the
/// segments themselves with `full_sets` (a pencil set holds up to hundreds, which
/// at 1 kHz would make the estimates most of the file; the scene draws them at its own rate).
pub fn estimate_json(time: u64, estimate: &Estimate, full_sets: bool) -> Vec<u8> {
    let message = EstimateMessage {
        time: seconds(time),
        kind: estimate.kind().as_str(),
        k_range: estimate.k_range().map(|(a, b)| [a, b]),
        selected: match estimate.tracked() {
            Some(h) => Some(Selected::Tracked(h.into())),
            None => estimate
                .selected()
                .map(|c| Selected::SingleSample(c.into())),
        },
        single_sample: estimate
            .selected()
            .filter(|_| estimate.searched())
            .map(Into::into),
        held: estimate.held().map(Into::into),
        // Most cells of a thick set are improbable: at 1 kHz they would be most of the file.
        candidates: estimate
            .candidates()
            .iter()
            .filter(|c| {
                full_sets
                    || c.probability >= MIN_LISTED
                    || estimate.selected().is_some_and(|s| std::ptr::eq(s, *c))
            })
            .map(Into::into)
            .collect(),
        segment_count: estimate.segments().len(),
        segments: full_sets.then(|| {
            estimate
                .segments()
                .iter()
                .map(|s| SegmentMessage {
                    link: s.link,
                    a: s.a.coords.into(),
                    b: s.b.coords.into(),
                    force_a: s.force_a.into(),
                    force_b: s.force_b.into(),
                    rank_deficiency: s.rank_deficiency,
                })
                .collect()
        }),
        face_count: estimate.faces().len(),
        dropped: estimate.dropped(),
        truncated: estimate.truncated(),
        tracked: estimate.tracked().map(Into::into),
        hypotheses: estimate
            .hypotheses()
            .iter()
            .filter(|h| full_sets || h.probability >= MIN_LISTED)
            .map(Into::into)
            .collect(),
    };
    // A struct of numbers, strings and options always serializes (non-finite numbers become null).
    serde_json::to_vec(&message).unwrap_or_default()
}

/// Faces of the reported set a scene draws at most: a thick set can hold thousands, which at the scene's
/// rate would make the scene most of the file.
const MAX_DRAWN_FACES: usize = 256;

/// The faces a scene draws: the most probable ones holding 99 % of the set's probability, at most
/// [`MAX_DRAWN_FACES`] (the first ones where the faces carry no probability, as the published methods').
fn drawn_faces(faces: &[FaceMember]) -> Vec<FaceMember> {
    let mut sorted = faces.to_vec();
    sorted.sort_by(|a, b| b.probability.total_cmp(&a.probability));
    let total: f64 = sorted.iter().map(|f| f.probability).sum();
    let mut held = 0.0;
    sorted
        .into_iter()
        .take_while(|f| {
            let more = total <= 0.0 || held < 0.99 * total;
            held += f.probability;
            more
        })
        .take(MAX_DRAWN_FACES)
        .collect()
}

/// `/contact/wrench`: the selected force F and its moment p × F about the origin of `frame` (the base
/// frame the estimate is expressed in) — the wrench at the frame origin, which with F fixes the action line.
pub fn wrench_cdr(time: u64, frame: &str, selected: &Reported) -> Vec<u8> {
    let message = WrenchStamped {
        header: Header {
            stamp: Time::from_nanos(time),
            frame_id: frame.to_string(),
        },
        wrench: Wrench {
            force: selected.force.into(),
            torque: selected.point.coords.cross(&selected.force).into(),
        },
    };
    ros_messages::encode_cdr(&message)
}

/// `/tf`: the pose of every moving link in the base frame at `time` [ns], as `tf2_msgs/msg/TFMessage` (CDR),
/// each frame named after its URDF link, so that Foxglove's 3-D panel draws the scene against the robot.
pub fn tf_cdr(time: u64, model: &RobotModel, kin: &Kinematics) -> Vec<u8> {
    let transforms = model
        .link_names()
        .iter()
        .enumerate()
        .map(|(i, link)| {
            let pose = kin.link_pose(i + 1);
            let q = pose.rotation.into_inner();
            TransformStamped {
                header: Header {
                    stamp: Time::from_nanos(time),
                    frame_id: model.base_link().to_string(),
                },
                child_frame_id: link.clone(),
                transform: Transform {
                    translation: pose.translation.vector.into(),
                    rotation: Quaternion {
                        x: q.i,
                        y: q.j,
                        z: q.k,
                        w: q.w,
                    },
                },
            }
        })
        .collect();
    ros_messages::encode_cdr(&TfMessage { transforms })
}

#[derive(Serialize)]
struct FoxgloveTime {
    sec: u64,
    nsec: u32,
}

#[derive(Clone, Copy, Serialize)]
struct Point {
    x: f64,
    y: f64,
    z: f64,
}

impl From<Point3<f64>> for Point {
    fn from(p: Point3<f64>) -> Self {
        Self {
            x: p.x,
            y: p.y,
            z: p.z,
        }
    }
}

#[derive(Serialize)]
struct Orientation {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

#[derive(Serialize)]
struct Pose {
    position: Point,
    orientation: Orientation,
}

impl Pose {
    fn at(position: Point3<f64>, rotation: UnitQuaternion<f64>) -> Self {
        let q = rotation.into_inner();
        Self {
            position: position.into(),
            orientation: Orientation {
                x: q.i,
                y: q.j,
                z: q.k,
                w: q.w,
            },
        }
    }
    fn identity() -> Self {
        Self::at(Point3::origin(), UnitQuaternion::identity())
    }
}

#[derive(Clone, Copy, Serialize)]
struct Color {
    r: f64,
    g: f64,
    b: f64,
    a: f64,
}

const SELECTED: Color = Color {
    r: 0.9,
    g: 0.1,
    b: 0.1,
    a: 1.0,
};
const MEMBER: Color = Color {
    r: 1.0,
    g: 0.6,
    b: 0.0,
    a: 0.8,
};
const HELD: Color = Color {
    r: 0.2,
    g: 0.4,
    b: 1.0,
    a: 1.0,
};
const HYPOTHESIS: Color = Color {
    r: 0.7,
    g: 0.2,
    b: 0.9,
    a: 0.7,
};
const TRUTH: Color = Color {
    r: 0.1,
    g: 0.8,
    b: 0.2,
    a: 1.0,
};

#[derive(Serialize)]
struct Arrow {
    pose: Pose,
    shaft_length: f64,
    shaft_diameter: f64,
    head_length: f64,
    head_diameter: f64,
    color: Color,
}

#[derive(Serialize)]
struct Sphere {
    pose: Pose,
    size: Point,
    color: Color,
}

#[derive(Serialize)]
struct Lines {
    #[serde(rename = "type")]
    kind: u8,
    pose: Pose,
    thickness: f64,
    scale_invariant: bool,
    points: Vec<Point>,
    color: Color,
    colors: [Color; 0],
    indices: [u32; 0],
}

#[derive(Serialize)]
struct Triangles {
    pose: Pose,
    points: Vec<Point>,
    color: Color,
    colors: [Color; 0],
    indices: [u32; 0],
}

#[derive(Serialize)]
struct KeyValue {
    key: &'static str,
    value: String,
}

#[derive(Serialize)]
struct Entity {
    timestamp: FoxgloveTime,
    frame_id: String,
    id: &'static str,
    lifetime: FoxgloveTime,
    frame_locked: bool,
    metadata: Vec<KeyValue>,
    arrows: Vec<Arrow>,
    spheres: Vec<Sphere>,
    lines: Vec<Lines>,
    triangles: Vec<Triangles>,
    // Required by the schema; contactid draws none of them.
    cubes: [u8; 0],
    cylinders: [u8; 0],
    texts: [u8; 0],
    models: [u8; 0],
}

#[derive(Serialize)]
struct SceneUpdate {
    deletions: [u8; 0],
    entities: [Entity; 1],
}

/// Arrow length per newton of force [m/N]: 100 N is drawn 0.2 m long.
const ARROW_SCALE: f64 = 0.002;

/// An arrow of `force` ending at `point` (the force pushes onto the surface there).
fn force_arrow(point: &Point3<f64>, force: &Vector3<f64>, color: Color) -> Option<Arrow> {
    let magnitude = force.norm();
    if !(magnitude.is_finite() && magnitude > 0.0) {
        return None;
    }
    let direction = force / magnitude;
    let length = (ARROW_SCALE * magnitude).clamp(0.03, 0.5);
    let rotation =
        UnitQuaternion::rotation_between(&Vector3::x(), &direction).unwrap_or_else(|| {
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
        });
    Some(Arrow {
        pose: Pose::at(point - direction * length, rotation),
        shaft_length: 0.75 * length,
        shaft_diameter: 0.01,
        head_length: 0.25 * length,
        head_diameter: 0.025,
        color,
    })
}

fn sphere(point: &Point3<f64>, diameter: f64, color: Color) -> Sphere {
    Sphere {
        pose: Pose::at(*point, UnitQuaternion::identity()),
        size: Point {
            x: diameter,
            y: diameter,
            z: diameter,
        },
        color,
    }
}

/// `/contact/scene` for the estimate of the call whose kinematics is `kin`: the reported force (tracked, else
/// selected) as an arrow onto its point, the tracker's hypotheses sized by probability, the candidate points, the held contact of Algorithm 16, the set's segments as
/// lines, a surface region's faces as triangles, and the true contact points when the log has them. An
/// update without contact carries an empty entity, which clears the previous drawing.
pub fn scene_json(
    time: u64,
    model: &RobotModel,
    kin: &Kinematics,
    estimate: &Estimate,
    truth: &[Point3<f64>],
) -> Vec<u8> {
    let mut arrows = Vec::new();
    let mut spheres = Vec::new();
    if let Some(c) = estimate.reported() {
        arrows.extend(force_arrow(&c.point, &c.force, SELECTED));
        spheres.push(sphere(&c.point, 0.02, SELECTED));
    }
    spheres.extend(
        estimate
            .hypotheses()
            .iter()
            .filter(|h| h.probability >= MIN_LISTED)
            .map(|h| sphere(&h.point, 0.008 + 0.012 * h.probability.sqrt(), HYPOTHESIS)),
    );
    if let Some(c) = estimate.held() {
        arrows.extend(force_arrow(&c.point, &c.force, HELD));
        spheres.push(sphere(&c.point, 0.02, HELD));
    }
    spheres.extend(
        estimate
            .candidates()
            .iter()
            .map(|c| sphere(&c.point, 0.012, MEMBER)),
    );
    spheres.extend(truth.iter().map(|p| sphere(p, 0.015, TRUTH)));
    let segment_points: Vec<Point> = estimate
        .segments()
        .iter()
        .flat_map(|s| [s.a.into(), s.b.into()])
        .collect();
    let lines = (!segment_points.is_empty())
        .then(|| Lines {
            kind: 2,
            pose: Pose::identity(),
            thickness: 3.0,
            scale_invariant: true,
            points: segment_points,
            color: MEMBER,
            colors: [],
            indices: [],
        })
        .into_iter()
        .collect();
    let face_points: Vec<Point> = drawn_faces(estimate.faces())
        .iter()
        .filter_map(|f| {
            let surface = model.surface(f.link)?;
            let pose = kin.link_pose(f.link);
            Some(f.triangles(surface, pose).flatten().map(Point::from))
        })
        .flatten()
        .collect();
    let triangles = (!face_points.is_empty())
        .then(|| Triangles {
            pose: Pose::identity(),
            points: face_points,
            color: MEMBER,
            colors: [],
            indices: [],
        })
        .into_iter()
        .collect();
    let mut metadata = vec![KeyValue {
        key: "kind",
        value: estimate.kind().as_str().to_string(),
    }];
    if let Some(c) = estimate.reported() {
        metadata.push(KeyValue {
            key: "link",
            value: c.link.to_string(),
        });
        metadata.push(KeyValue {
            key: "force_n",
            value: format!("{:.1}", c.force.norm()),
        });
    }
    let update = SceneUpdate {
        deletions: [],
        entities: [Entity {
            timestamp: FoxgloveTime {
                sec: time / 1_000_000_000,
                nsec: (time % 1_000_000_000) as u32,
            },
            frame_id: model.base_link().to_string(),
            id: "contact",
            lifetime: FoxgloveTime { sec: 0, nsec: 0 },
            frame_locked: false,
            metadata,
            arrows,
            spheres,
            lines,
            triangles,
            cubes: [],
            cylinders: [],
            texts: [],
            models: [],
        }],
    };
    serde_json::to_vec(&update).unwrap_or_default()
}

/// The JSON schema of `/contact/mode`.
pub const MODE_SCHEMA: &str = r##"{"type":"object","title":"contactid.Mode","description":"The interaction handler's state and reaction (thesis ch. 5)","properties":{"time":{"type":"number","description":"log time [s]"},"state":{"type":"string"},"mode":{"type":"string","enum":["non_contact","contact","pause","compliant","redundant","obstacle_avoidance","emergency_stop"]},"stop":{"type":"boolean"},"follow_trajectory":{"type":"boolean"},"stiffness_scale":{"type":"number"},"use_redundancy":{"type":"boolean"},"requires_operator":{"type":"boolean"},"obstacle":{"type":["array","null"],"items":{"type":"number"}},"probability_hard":{"type":["number","null"],"description":"the Soft/Hard network's P(hard) for the current contact"},"classes":{"type":"object","properties":{"duration":{"type":["string","null"]},"nature":{"type":["string","null"]},"location":{"type":["string","null"]},"intent":{"type":["string","null"]}}}},"required":["time","state","mode"]}"##;

#[derive(Serialize)]
struct ClassesMessage {
    duration: Option<&'static str>,
    nature: Option<&'static str>,
    location: Option<&'static str>,
    intent: Option<&'static str>,
}

#[derive(Serialize)]
struct ModeMessage<'a> {
    time: f64,
    probability_hard: Option<f64>,
    state: &'a str,
    mode: &'static str,
    stop: bool,
    follow_trajectory: bool,
    stiffness_scale: f64,
    use_redundancy: bool,
    requires_operator: bool,
    obstacle: Option<[f64; 3]>,
    classes: ClassesMessage,
}

/// `/contact/mode`: the handler's state after this sample, its reaction and the classes it saw.
pub fn mode_json(
    time: u64,
    state: &str,
    reaction: &Reaction,
    classes: Classes,
    probability_hard: Option<f64>,
) -> Vec<u8> {
    let message = ModeMessage {
        probability_hard,
        time: seconds(time),
        state,
        mode: reaction.mode.as_str(),
        stop: reaction.stop,
        follow_trajectory: reaction.follow_trajectory,
        stiffness_scale: reaction.stiffness_scale,
        use_redundancy: reaction.use_redundancy,
        requires_operator: reaction.requires_operator,
        obstacle: reaction.obstacle.map(|p| p.coords.into()),
        classes: ClassesMessage {
            duration: classes.duration.map(Duration::as_str),
            nature: classes.nature.map(Nature::as_str),
            location: classes.location.map(Location::as_str),
            intent: classes.intent.map(Intent::as_str),
        },
    };
    serde_json::to_vec(&message).unwrap_or_default()
}

fn seconds(time: u64) -> f64 {
    time as f64 * 1e-9
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_arrow_ends_at_the_point_along_the_force() {
        let point = Point3::new(0.1, -0.2, 0.5);
        for force in [
            Vector3::new(0.0, 0.0, -80.0),
            Vector3::new(-30.0, 0.0, 0.0),
            Vector3::new(10.0, -20.0, 5.0),
        ] {
            let arrow = force_arrow(&point, &force, SELECTED).unwrap();
            let o = &arrow.pose.orientation;
            let rotation =
                UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(o.w, o.x, o.y, o.z));
            let tail = Point3::new(
                arrow.pose.position.x,
                arrow.pose.position.y,
                arrow.pose.position.z,
            );
            let length = arrow.shaft_length + arrow.head_length;
            let tip = tail + rotation * Vector3::x() * length;
            assert!((tip - point).norm() < 1e-12, "{force}");
            assert!((length - (ARROW_SCALE * force.norm()).clamp(0.03, 0.5)).abs() < 1e-12);
        }
        assert!(force_arrow(&point, &Vector3::zeros(), SELECTED).is_none());
    }
}
