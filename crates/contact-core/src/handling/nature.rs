//! Soft or Hard from the joint torques (thesis §5.2.3, Fig. 5.3): a 1-D convolutional network reads a fixed
//! window of external joint torques from the moment a contact is first felt and gives the probability that
//! the contact is hard (the environment) rather than soft (a person).
//!
//! The window ([`OnsetWindow`]) starts at the first sample where some |τ_i| reaches its detection threshold
//! δ_τ,i (1.12) — the estimator's own test — and holds the next W samples; a start followed by
//! [`RESTART_AFTER`] samples without detection was noise and is dropped. The network sees the window
//! scaled by its largest torque norm S = maxₜ ‖τ(t)‖: channels τ_i(t)/S, i = 1…n, and ‖τ(t)‖/S — the shape
//! of the contact's onset, not its level (how hard a person pushes says nothing of their stiffness).
//! Layers: convolutions x ↦ ReLU(b + Σ w ⋆ x) ("same" zero padding, stride s), the mean over time, and one
//! dense logit z; P(hard) = 1 / (1 + e⁻ᶻ).
//!
//! Text form of a network (numbers separated by white space, `#` starts a comment):
//!
//! ```text
//! contactid-nature 1
//! joints 7          # n
//! window 64         # W samples
//! period 0.001      # the sample period it was trained at [s]
//! conv 8 16 7 1     # inputs outputs kernel stride, then outputs·inputs·kernel weights w[o][i][j], outputs biases
//! …
//! dense 16          # inputs, then the inputs weights and one bias
//! …
//! ```
//!
//! Inference and [`NatureClassifier::update`] are allocation-free: the workspace is allocated with the
//! classifier.

use std::path::{Path, PathBuf};

use super::classes::Nature;
use crate::model::MAX_JOINTS;

/// Longest window \[samples\].
pub const MAX_WINDOW: usize = 256;
/// Most channels of any layer.
pub const MAX_WIDTH: usize = 64;
/// Samples without detection after which a window being collected starts over.
pub const RESTART_AFTER: usize = 5;

const MAGIC: &str = "contactid-nature 1";

/// What is wrong with a network file or with the torques given to a classifier.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum NatureError {
    /// The network's text is wrong at `line` (1-based).
    #[error("line {line}: {what}")]
    Parse {
        /// The line, counted from 1.
        line: usize,
        /// What is wrong on it.
        what: String,
    },
    /// Torques or thresholds of `got` joints for a network of `expected`.
    #[error("the torques have {got} entries, the network reads {expected} joints")]
    Joints {
        /// The entries given.
        got: usize,
        /// The joints the network reads.
        expected: usize,
    },
    /// A torque that is NaN or infinite.
    #[error("torque {index} is {value}: every torque must be finite")]
    NotFinite {
        /// Its index in the sample.
        index: usize,
        /// Its value \[N·m\].
        value: f64,
    },
    /// A window of `got` samples for a network that reads `expected`.
    #[error("a window of {got} samples, the network reads {expected}")]
    Window {
        /// The samples given.
        got: usize,
        /// The window W the network reads.
        expected: usize,
    },
    /// A detection threshold that is not finite and positive.
    #[error("threshold {index} = {value}: each threshold must be finite and > 0")]
    Threshold {
        /// Its joint's index.
        index: usize,
        /// Its value \[N·m\].
        value: f64,
    },
    /// A window and an input buffer of [`network_input`] that do not fit `joints`.
    #[error(
        "{window} torques of {joints} joints into an input of {input}: the window must be whole samples, the input (n + 1)·W"
    )]
    InputShape {
        /// The torques given (W·n expected).
        window: usize,
        /// The joints n.
        joints: usize,
        /// The input buffer's length ((n + 1)·W expected).
        input: usize,
    },
    /// An onset window of this many thresholds: one per joint, 1 to `MAX_JOINTS`.
    #[error("{0} thresholds: one per joint, 1 to {MAX_JOINTS}")]
    Thresholds(usize),
    /// An onset window of this many samples: 1 to [`MAX_WINDOW`].
    #[error("a window of {0} samples: must be 1 to {MAX_WINDOW}")]
    WindowLength(usize),
}

/// Why a network file gave no network: the file, and the reading or parsing error as the source.
#[derive(Debug, thiserror::Error)]
pub enum NetworkFileError {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Read {
        /// The network's file.
        path: PathBuf,
        /// The reading error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not a network.
    #[error("{}: {source}", path.display())]
    Parse {
        /// The network's file.
        path: PathBuf,
        /// What is wrong in it.
        #[source]
        source: NatureError,
    },
}

/// A convolution: `kernel × inputs × outputs` weights (tap-major, see [`convolve`]), `outputs` biases.
#[derive(Clone, Debug, PartialEq)]
struct Convolution {
    inputs: usize,
    outputs: usize,
    kernel: usize,
    stride: usize,
    weights: Vec<f64>,
    bias: Vec<f64>,
}

/// The Soft/Hard network: immutable once read.
#[derive(Clone, Debug, PartialEq)]
pub struct NatureNetwork {
    joints: usize,
    window: usize,
    period: f64,
    convolutions: Vec<Convolution>,
    dense: Vec<f64>,
    dense_bias: f64,
}

impl NatureNetwork {
    /// The network in the text file at `path` ([`parse`](Self::parse)).
    pub fn from_file(path: &Path) -> Result<Self, NetworkFileError> {
        let text = std::fs::read_to_string(path).map_err(|source| NetworkFileError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text).map_err(|source| NetworkFileError::Parse {
            path: path.to_path_buf(),
            source,
        })
    }

    /// The network trained for the iiwa 14 at 1 kHz on the torques its joint torque sensors report
    /// (simulated contacts), compiled in (crate `contact-assets`): equal to [`NatureNetwork::from_file`] of
    /// `assets/iiwa/soft_hard_network.txt`.
    pub fn iiwa14() -> Result<Self, NatureError> {
        Self::parse(contact_assets::iiwa14::SOFT_HARD_NETWORK)
    }

    /// The iiwa 14's network trained on the momentum observer's torques (K_O = 50/s), compiled in: equal to
    /// [`NatureNetwork::from_file`] of `assets/iiwa/soft_hard_network_observer.txt`.
    pub fn iiwa14_observer() -> Result<Self, NatureError> {
        Self::parse(contact_assets::iiwa14::SOFT_HARD_NETWORK_OBSERVER)
    }

    /// Reads the text form; every size is checked against its neighbours and the capacities.
    pub fn parse(text: &str) -> Result<Self, NatureError> {
        let mut tokens = Tokens::new(text);
        for expected in MAGIC.split(' ') {
            let (line, word) = tokens.next("the header")?;
            if word != expected {
                return Err(parse_error(line, format!("not a `{MAGIC}` file")));
            }
        }
        tokens.keyword("joints")?;
        let joints = tokens.count("joints", MAX_JOINTS)?;
        tokens.keyword("window")?;
        let window = tokens.count("window", MAX_WINDOW)?;
        tokens.keyword("period")?;
        let (line, _) = tokens.peek("period")?;
        let period = tokens.numbers("period", 1)?[0];
        if period <= 0.0 {
            return Err(parse_error(line, "period must be > 0".into()));
        }
        let mut convolutions = Vec::new();
        let mut width = joints + 1;
        loop {
            let (line, word) = tokens.next("`conv` or `dense`")?;
            match word {
                "conv" => {
                    let inputs = tokens.count("conv inputs", MAX_WIDTH)?;
                    let outputs = tokens.count("conv outputs", MAX_WIDTH)?;
                    let kernel = tokens.count("conv kernel", MAX_WINDOW)?;
                    let stride = tokens.count("conv stride", MAX_WINDOW)?;
                    if inputs != width {
                        let what = format!("conv reads {inputs} channels, {width} arrive");
                        return Err(parse_error(line, what));
                    }
                    if kernel % 2 == 0 {
                        return Err(parse_error(line, format!("kernel {kernel}: must be odd")));
                    }
                    let file_order = tokens.numbers("conv weight", outputs * inputs * kernel)?;
                    let mut weights = vec![0.0; file_order.len()];
                    for o in 0..outputs {
                        for i in 0..inputs {
                            for j in 0..kernel {
                                weights[(j * inputs + i) * outputs + o] =
                                    file_order[(o * inputs + i) * kernel + j];
                            }
                        }
                    }
                    let bias = tokens.numbers("conv bias", outputs)?;
                    convolutions.push(Convolution {
                        inputs,
                        outputs,
                        kernel,
                        stride,
                        weights,
                        bias,
                    });
                    width = outputs;
                }
                "dense" => {
                    let inputs = tokens.count("dense inputs", MAX_WIDTH)?;
                    if inputs != width {
                        let what = format!("dense reads {inputs} channels, {width} arrive");
                        return Err(parse_error(line, what));
                    }
                    let dense = tokens.numbers("dense weight", inputs)?;
                    let dense_bias = tokens.numbers("dense bias", 1)?[0];
                    if let Ok((line, word)) = tokens.next("") {
                        return Err(parse_error(line, format!("`{word}` after the dense layer")));
                    }
                    return Ok(Self {
                        joints,
                        window,
                        period,
                        convolutions,
                        dense,
                        dense_bias,
                    });
                }
                other => {
                    let what = format!("`conv` or `dense` expected, found `{other}`");
                    return Err(parse_error(line, what));
                }
            }
        }
    }

    /// The joints n whose torques it reads.
    pub fn joints(&self) -> usize {
        self.joints
    }
    /// W \[samples\].
    pub fn window(&self) -> usize {
        self.window
    }
    /// The sample period the network was trained at \[s\]: windows of another rate span another time.
    pub fn period(&self) -> f64 {
        self.period
    }

    /// P(hard) for a window of W samples of n torques, time-major (`window[t·n + i]` = τ_i(t)).
    pub fn probability_hard(
        &self,
        window: &[f64],
        workspace: &mut NatureWorkspace,
    ) -> Result<f64, NatureError> {
        let (n, w) = (self.joints, self.window);
        if window.len() != n * w {
            return Err(NatureError::Window {
                got: window.len() / n.max(1),
                expected: w,
            });
        }
        if let Some((index, &value)) = window.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(NatureError::NotFinite {
                index: index % n,
                value,
            });
        }
        let NatureWorkspace { input, output } = workspace;
        network_input(window, n, &mut output[..(n + 1) * w])?;
        for c in 0..=n {
            for t in 0..w {
                input[t * (n + 1) + c] = output[c * w + t];
            }
        }
        let mut length = w;
        for layer in &self.convolutions {
            length = convolve(layer, &input[..length * layer.inputs], length, output);
            std::mem::swap(input, output);
        }
        let width = self.dense.len();
        let mut logit = self.dense_bias;
        for (c, weight) in self.dense.iter().enumerate() {
            let sum: f64 = (0..length).map(|t| input[t * width + c]).sum();
            logit += weight * sum / length as f64;
        }
        Ok(1.0 / (1.0 + (-logit).exp()))
    }
}

/// Hard when P(hard) ≥ ½.
pub fn nature_of(probability_hard: f64) -> Nature {
    if probability_hard >= 0.5 {
        Nature::Hard
    } else {
        Nature::Soft
    }
}

fn parse_error(line: usize, what: String) -> NatureError {
    NatureError::Parse { line, what }
}

/// The words of a network file with their line numbers.
struct Tokens<'a> {
    words: Vec<(usize, &'a str)>,
    at: usize,
}

impl<'a> Tokens<'a> {
    fn new(text: &'a str) -> Self {
        let words = text
            .lines()
            .enumerate()
            .flat_map(|(number, line)| {
                let content = line.split('#').next().unwrap_or("");
                content
                    .split_whitespace()
                    .map(move |word| (number + 1, word))
            })
            .collect();
        Self { words, at: 0 }
    }

    fn peek(&self, what: &str) -> Result<(usize, &'a str), NatureError> {
        self.words.get(self.at).copied().ok_or_else(|| {
            let line = self.words.last().map_or(1, |(line, _)| *line);
            parse_error(line, format!("the file ends where {what} was expected"))
        })
    }

    fn next(&mut self, what: &str) -> Result<(usize, &'a str), NatureError> {
        let token = self.peek(what)?;
        self.at += 1;
        Ok(token)
    }

    fn keyword(&mut self, expected: &str) -> Result<(), NatureError> {
        let (line, word) = self.next(expected)?;
        if word != expected {
            return Err(parse_error(
                line,
                format!("`{expected}` expected, found `{word}`"),
            ));
        }
        Ok(())
    }

    fn count(&mut self, name: &str, max: usize) -> Result<usize, NatureError> {
        let (line, word) = self.next(name)?;
        let value: usize = word
            .parse()
            .map_err(|_| parse_error(line, format!("{name}: `{word}` is not a count")))?;
        if !(1..=max).contains(&value) {
            return Err(parse_error(
                line,
                format!("{name} = {value}: must be in 1..={max}"),
            ));
        }
        Ok(value)
    }

    fn numbers(&mut self, name: &str, count: usize) -> Result<Vec<f64>, NatureError> {
        (0..count)
            .map(|_| {
                let (line, word) = self.next(name)?;
                match word.parse::<f64>() {
                    Ok(value) if value.is_finite() => Ok(value),
                    _ => Err(parse_error(
                        line,
                        format!("{name}: `{word}` is not a finite number"),
                    )),
                }
            })
            .collect()
    }
}

/// The network's input (channel-major, `(n + 1) × W`) for a time-major window of W samples of n torques:
/// τ_i(t)/S and ‖τ(t)‖/S with S = maxₜ ‖τ(t)‖ (all zero when the window is).
pub fn network_input(window: &[f64], joints: usize, input: &mut [f64]) -> Result<(), NatureError> {
    let length = window.len().checked_div(joints).unwrap_or(0);
    if length == 0 || length * joints != window.len() || input.len() != (joints + 1) * length {
        return Err(NatureError::InputShape {
            window: window.len(),
            joints,
            input: input.len(),
        });
    }
    let norm = |t: usize| {
        window[t * joints..(t + 1) * joints]
            .iter()
            .map(|x| x * x)
            .sum::<f64>()
            .sqrt()
    };
    let scale = (0..length).map(norm).fold(0.0, f64::max);
    let inverse = if scale > 0.0 { 1.0 / scale } else { 0.0 };
    for t in 0..length {
        for i in 0..joints {
            input[i * length + t] = window[t * joints + i] * inverse;
        }
        input[joints * length + t] = norm(t) * inverse;
    }
    Ok(())
}

/// One convolution with ReLU over `length` samples, activations time-major (`x[t·width + c]`); returns the
/// output length. The weights are kept tap-major (`w[(j·inputs + i)·outputs + o]`), so that the innermost
/// loop runs over the contiguous outputs of one time step.
fn convolve(layer: &Convolution, input: &[f64], length: usize, output: &mut [f64]) -> usize {
    let (pad, stride) = (layer.kernel / 2, layer.stride);
    let (inputs, outputs) = (layer.inputs, layer.outputs);
    let out_length = length.div_ceil(stride);
    for t in 0..out_length {
        let out = &mut output[t * outputs..(t + 1) * outputs];
        out.copy_from_slice(&layer.bias);
        for j in 0..layer.kernel {
            let Some(at) = (t * stride + j).checked_sub(pad).filter(|&at| at < length) else {
                continue;
            };
            let x = &input[at * inputs..(at + 1) * inputs];
            let taps = &layer.weights[j * inputs * outputs..(j + 1) * inputs * outputs];
            for (&xi, w) in x.iter().zip(taps.chunks_exact(outputs)) {
                for (y, w) in out.iter_mut().zip(w) {
                    *y += xi * w;
                }
            }
        }
        out.iter_mut().for_each(|y| *y = y.max(0.0));
    }
    out_length
}

/// Scratch space of one inference, allocated once.
#[derive(Clone, Debug)]
pub struct NatureWorkspace {
    input: Vec<f64>,
    output: Vec<f64>,
}

impl Default for NatureWorkspace {
    fn default() -> Self {
        Self {
            input: vec![0.0; MAX_WIDTH * MAX_WINDOW],
            output: vec![0.0; MAX_WIDTH * MAX_WINDOW],
        }
    }
}

/// The first W samples of external torques from the moment a contact is felt.
#[derive(Clone, Debug)]
pub struct OnsetWindow {
    thresholds: [f64; MAX_JOINTS],
    joints: usize,
    window: usize,
    samples: Vec<f64>,
    len: usize,
    /// Samples since the torques last reached a threshold.
    quiet: usize,
}

impl OnsetWindow {
    /// A window of `window` samples for torques detected at `thresholds` (δ_τ,i of (1.12), one per joint).
    pub fn new(thresholds: &[f64], window: usize) -> Result<Self, NatureError> {
        if !(1..=MAX_JOINTS).contains(&thresholds.len()) {
            return Err(NatureError::Thresholds(thresholds.len()));
        }
        if !(1..=MAX_WINDOW).contains(&window) {
            return Err(NatureError::WindowLength(window));
        }
        let mut fixed = [0.0; MAX_JOINTS];
        for (index, (&value, slot)) in thresholds.iter().zip(&mut fixed).enumerate() {
            if !(value.is_finite() && value > 0.0) {
                return Err(NatureError::Threshold { index, value });
            }
            *slot = value;
        }
        Ok(Self {
            thresholds: fixed,
            joints: thresholds.len(),
            window,
            samples: vec![0.0; window * thresholds.len()],
            len: 0,
            quiet: 0,
        })
    }

    /// Whether some torque reaches its threshold.
    pub fn detects(&self, tau: &[f64]) -> bool {
        tau.iter()
            .zip(&self.thresholds[..self.joints])
            .any(|(t, threshold)| t.abs() >= *threshold)
    }

    /// Takes one sample (n finite torques, checked by the caller); true once the window is complete.
    pub fn push(&mut self, tau: &[f64]) -> bool {
        if self.is_complete() {
            return true;
        }
        let detected = self.detects(tau);
        if self.len == 0 && !detected {
            return false;
        }
        self.quiet = if detected { 0 } else { self.quiet + 1 };
        if self.quiet >= RESTART_AFTER {
            self.clear();
            return false;
        }
        let n = self.joints;
        self.samples[self.len * n..(self.len + 1) * n].copy_from_slice(tau);
        self.len += 1;
        self.is_complete()
    }

    /// All W samples of the window are in: the network can read it.
    pub fn is_complete(&self) -> bool {
        self.len == self.window
    }

    /// The samples so far, time-major.
    pub fn samples(&self) -> &[f64] {
        &self.samples[..self.len * self.joints]
    }

    /// Empties the window: the next sample that reaches a threshold starts a new one.
    pub fn clear(&mut self) {
        self.len = 0;
        self.quiet = 0;
    }
}

/// The network applied to each contact: the window from its onset, then the verdict, held until the
/// torques have stayed under their thresholds for `release` samples.
#[derive(Clone, Debug)]
pub struct NatureClassifier {
    network: NatureNetwork,
    window: OnsetWindow,
    workspace: NatureWorkspace,
    release: usize,
    quiet: usize,
    verdict: Option<(Nature, f64)>,
}

impl NatureClassifier {
    /// `network` on windows that start where a torque first reaches its joint's threshold of
    /// `thresholds` \[N·m\] (one per joint), each verdict held until the torques have stayed under them
    /// for `release` samples (at least 1).
    pub fn new(
        network: NatureNetwork,
        thresholds: &[f64],
        release: usize,
    ) -> Result<Self, NatureError> {
        if thresholds.len() != network.joints {
            return Err(NatureError::Joints {
                got: thresholds.len(),
                expected: network.joints,
            });
        }
        Ok(Self {
            window: OnsetWindow::new(thresholds, network.window)?,
            network,
            workspace: NatureWorkspace::default(),
            release: release.max(1),
            quiet: 0,
            verdict: None,
        })
    }

    /// The network it applies.
    pub fn network(&self) -> &NatureNetwork {
        &self.network
    }

    /// One sample of external torques; the current contact's nature once its window is complete.
    pub fn update(&mut self, tau: &[f64]) -> Result<Option<Nature>, NatureError> {
        if tau.len() != self.network.joints {
            return Err(NatureError::Joints {
                got: tau.len(),
                expected: self.network.joints,
            });
        }
        if let Some((index, &value)) = tau.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(NatureError::NotFinite { index, value });
        }
        if self.verdict.is_some() {
            self.quiet = if self.window.detects(tau) {
                0
            } else {
                self.quiet + 1
            };
            if self.quiet >= self.release {
                self.reset();
            }
        } else if self.window.push(tau) {
            let p = self
                .network
                .probability_hard(self.window.samples(), &mut self.workspace)?;
            self.verdict = Some((nature_of(p), p));
            self.quiet = 0;
        }
        Ok(self.nature())
    }

    /// The current contact's nature, once classified (`None` before, and after its release).
    pub fn nature(&self) -> Option<Nature> {
        self.verdict.map(|(nature, _)| nature)
    }

    /// P(hard) of the current contact, once classified.
    pub fn probability_hard(&self) -> Option<f64> {
        self.verdict.map(|(_, p)| p)
    }

    /// Forgets the current contact.
    pub fn reset(&mut self) {
        self.window.clear();
        self.verdict = None;
        self.quiet = 0;
    }
}
