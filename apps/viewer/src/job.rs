//! The transformation job: a named worker thread running `sinew::transform::transform` (or
//! `transform_window` for a part of the motion),
//! reporting over a bounded channel and waking the UI with `request_repaint`. Cancel is an
//! atomic flag the optimizer's observer checks (the best iterate so far is returned).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, TrySendError, sync_channel};
use std::thread::JoinHandle;

use sinew::contact_plan::{ContactSettings, Treadmill, plan_contacts, sample_times};
use sinew::model::ModelSpec;
use sinew::solver::motion::Motion;
use sinew::spacetime::{Control, Terms};
use sinew::transform::{Conditions, TransformOptions, Transformed};

use crate::data::{Track, result_track};

/// One iterate as the UI sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct ProgressMsg {
    /// Pass index (0: first pass).
    pub pass: usize,
    /// Pass name.
    pub name: String,
    /// Passes planned.
    pub passes: usize,
    /// Iteration within the pass.
    pub iteration: u64,
    /// The objective's terms.
    pub terms: Terms,
    /// `‖∇ total‖`.
    pub gradient_norm: f64,
}

/// A finished transformation with its playback track.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The facade's result.
    pub transformed: Transformed,
    /// The result ready to play.
    pub track: Track,
    /// The conditions it was computed under.
    pub conditions: Conditions,
    /// The belt found or given (a treadmill setting only).
    pub belt: Option<String>,
    /// The contact plan's support check on the input (`sinew::contact_plan`): where the data
    /// give no stance where the dynamics need one, with the likely fix.
    pub contact_warnings: Vec<String>,
    /// The gait diagram: stance per foot (0 right, 1 left) on the original (the transformed
    /// window of it) and on the result, measured from foot heights and speeds
    /// (`sinew::transform::stance_spans`, the job's contact thresholds) \[s\].
    pub gait: [[Vec<(f64, f64)>; 2]; 2],
    /// Footprints of the original (the transformed window of it) and of the result, one per
    /// stance span of the gait diagram (`crate::data::footprints`).
    pub footprints: [Vec<crate::data::Footprint>; 2],
    /// The part of the input that was transformed \[s, input time\] (`None`: all of it).
    pub window: Option<(f64, f64)>,
    /// The changed body's strength factor per muscle (1 = unchanged; the bands' thickness).
    pub strength: Vec<f64>,
    /// It went on from an earlier result (`TransformOptions::resume`).
    pub resumed: bool,
}

/// What the worker sends.
#[derive(Debug)]
pub enum JobMsg {
    /// An iterate.
    Progress(ProgressMsg),
    /// The result.
    Done(Box<Outcome>),
    /// A readable reason it failed.
    Failed(String),
}

/// Everything a job needs (owned: it moves to the worker).
#[derive(Debug, Clone)]
pub struct JobInput {
    /// The motion's own model.
    pub base: ModelSpec,
    /// The motion to transform (the whole clip when `window` is given).
    pub motion: Motion,
    /// Only this part `[t0, t1]` of the motion \[s\], optimized with
    /// [`sinew::transform::WINDOW_PADDING`] of the motion around it (`None`: all of it).
    pub window: Option<(f64, f64)>,
    /// The conditions.
    pub conditions: Conditions,
    /// Optimizer settings (their contact thresholds are replaced by `contact`'s, resolved).
    pub options: TransformOptions,
    /// Which contact points may push (the treadmill resolved on `motion` when the job starts).
    pub contact: ContactSettings,
}

/// A running job.
pub struct Job {
    rx: Receiver<JobMsg>,
    cancel: Arc<AtomicBool>,
    handle: Option<JoinHandle<()>>,
}

/// Capacity of the progress channel (iterates beyond it are dropped, never the result).
pub const CHANNEL_CAPACITY: usize = 64;

impl Job {
    /// Starts `input` on a worker thread named `sinew-transform`; `repaint` is called after
    /// every message.
    ///
    /// # Errors
    /// The OS refusing a thread.
    pub fn spawn(input: JobInput, repaint: Arc<dyn Fn() + Send + Sync>) -> std::io::Result<Self> {
        let (tx, rx) = sync_channel(CHANNEL_CAPACITY);
        let cancel = Arc::new(AtomicBool::new(false));
        let flag = cancel.clone();
        let handle = std::thread::Builder::new()
            .name("sinew-transform".into())
            .spawn(move || run(&input, &tx, &flag, &*repaint))?;
        Ok(Self { rx, cancel, handle: Some(handle) })
    }

    /// Asks the optimizer to stop (it returns its best iterate).
    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::Relaxed);
    }

    /// Whether cancel was requested.
    #[must_use]
    pub fn is_cancelling(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }

    /// The next message, if any (`Err(())` once the worker is gone without a final message).
    #[allow(clippy::result_unit_err)]
    pub fn try_recv(&self) -> Result<Option<JobMsg>, ()> {
        match self.rx.try_recv() {
            Ok(m) => Ok(Some(m)),
            Err(TryRecvError::Empty) => Ok(None),
            Err(TryRecvError::Disconnected) => Err(()),
        }
    }
}

impl Drop for Job {
    fn drop(&mut self) {
        // A dropped job (new job, app closing) stops its worker; don't wait for it.
        self.cancel.store(true, Ordering::Relaxed);
        drop(self.handle.take());
    }
}

fn run(input: &JobInput, tx: &SyncSender<JobMsg>, cancel: &AtomicBool, repaint: &(dyn Fn() + Send + Sync)) {
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let mut observer = |p: &sinew::transform::Progress| {
            let msg = ProgressMsg {
                pass: p.pass,
                name: p.name.to_owned(),
                passes: p.passes,
                iteration: p.iterate.iteration,
                terms: p.iterate.terms,
                gradient_norm: p.iterate.gradient_norm,
            };
            // Progress is best effort: a full channel drops the iterate.
            match tx.try_send(JobMsg::Progress(msg)) {
                Ok(()) | Err(TrySendError::Full(_)) => repaint(),
                Err(TrySendError::Disconnected(_)) => return Control::Stop,
            }
            if cancel.load(Ordering::Relaxed) { Control::Stop } else { Control::Continue }
        };
        // The contact plan of the input, as `sinew transform` makes it: the belt resolved, and
        // the support check's warnings.
        let model = input.base.compile().map_err(|e| format!("the model does not compile: {e}"))?;
        let mut options = input.options.clone();
        let times = sample_times(input.motion.duration, options.sample_rate);
        let plan = plan_contacts(&model, &input.motion, &times, &input.contact);
        options.contact = plan.thresholds;
        let belt = match input.contact.treadmill {
            Treadmill::Off => None,
            Treadmill::Auto => Some(plan.estimate.summary()),
            Treadmill::Speed { .. } => Some(format!("treadmill belt {:.2} m/s", plan.belt[0].hypot(plan.belt[2]))),
        };
        let contact_warnings = plan.warnings.iter().map(ToString::to_string).collect();
        let (base, motion, conditions, options) = (&input.base, &input.motion, &input.conditions, &options);
        let transformed = match input.window {
            Some(w) => sinew::transform::transform_window(
                base,
                motion,
                w,
                sinew::transform::WINDOW_PADDING,
                conditions,
                options,
                &mut observer,
            ),
            None => sinew::transform::transform(base, motion, conditions, options, &mut observer),
        }
        .map_err(|e| format!("the transformation failed: {e}"))?;
        let track = result_track(&input.base, &input.conditions, &transformed).map_err(|e| format!("{e:#}"))?;
        let original = match input.window {
            Some((t0, t1)) => sinew::input::crop(&input.motion, t0, t1).map_err(|e| format!("{e}"))?,
            None => input.motion.clone(),
        };
        let rate = options.sample_rate;
        let gait = [
            sinew::transform::stance_spans(&model, &original, &options.contact, rate),
            sinew::transform::stance_spans(&transformed.model, &transformed.motion, &options.contact, rate),
        ];
        let footprints = [
            crate::data::footprints(&model, &original, &gait[0]),
            crate::data::footprints(&transformed.model, &transformed.motion, &gait[1]),
        ];
        let strength = input
            .conditions
            .resolve(&input.base)
            .map_err(|e| format!("the conditions: {e}"))?
            .strength
            .factors()
            .to_vec();
        Ok::<_, String>(Outcome {
            strength,
            resumed: input.options.resume.is_some(),
            transformed,
            track,
            conditions: input.conditions.clone(),
            belt,
            contact_warnings,
            gait,
            footprints,
            window: input.window,
        })
    }));
    let msg = match result {
        Ok(Ok(outcome)) => JobMsg::Done(Box::new(outcome)),
        Ok(Err(e)) => JobMsg::Failed(e),
        Err(panic) => JobMsg::Failed(format!(
            "the transformation stopped with an internal error: {}",
            sinew::job::panic_message(panic.as_ref())
        )),
    };
    // The final message waits for room (the UI drains the channel every frame).
    let _ = tx.send(msg);
    repaint();
}
