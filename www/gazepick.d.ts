// The JSON the page gets from gazepick-web: `WebDemo.load` / `summary` (Summary), `gazeAt` /
// `pointer` (GazeAnswer), `recording` (RecordingSummary). Field meanings are in the Rust docs
// (web/src/page.rs, core's pipeline.rs and session.rs); units are in the names.
//
// Checked against the JSON the Rust structs really give by tests/page.rs
// (`the_page_json_has_the_declared_shapes`): every declared field is there with its type, no
// field is there that is not declared. Kept to a small TypeScript subset that test reads:
// `export type` and `export interface` (with `extends`), fields `name: T;` or `name?: T;`, types
// number, string, boolean, null, unknown, string literals, `T[]`, tuples and unions.

export type Input = 'log' | 'robot-log' | 'cloud' | 'generated';
export type EmbedderName = 'onnx' | 'colour-texture' | 'fused';
/** A pixel `[x, y]`. */
export type Px = [number, number];
/** A box `[u0, v0, u1, v1)`, px. */
export type BoxArray = [number, number, number, number];
export type Vec3 = [number, number, number];

/** A box `[u0, u1) x [v0, v1)`, px. */
export interface BoxPx {
  u0: number;
  v0: number;
  u1: number;
  v1: number;
}

/** A scene generated in the page (`WebScene.summary`): seeds as decimal text (64-bit). */
export interface GeneratedSummary {
  spec: string;
  scene_seed: string;
  attempts: number;
  pose_hash: string;
  id_hash: string;
  size_px: [number, number];
  objects: GeneratedObject[];
  adapter: string;
}

/** One object of a generated scene's truth. */
export interface GeneratedObject {
  /** Its id in the id image. */
  id: number;
  name: string;
  visible_fraction: number;
  supported_by: number | null;
  center_m: Vec3;
}

/** What a load gives. */
export interface Summary {
  log: string;
  input: Input;
  robot_px: [number, number];
  estimate: EstimateRecord;
  objects: ObjectView[];
  glasses_px: [number, number];
  glasses_frames: number;
  replay: RunReport;
  /** The load is deferred: the robot view is not embedded yet and `replay` is empty until `WebDemo.replayRecorded`. */
  replay_pending: boolean;
  warnings: string[];
  truth: Truth | null;
  /** The robot views fused into `estimate` (the robot camera moved), against the first alone. */
  refinement: Refinement | null;
  timings_ms: LoadTimings;
}

export interface Refinement {
  views: number;
  /** The first view's stamp and the last's. */
  stamps_ns: [number, number];
  /** Per object of `estimate`: its centre's move from the first view's estimate, mm (null: not found there). */
  moved_mm: (number | null)[];
  truth: RefinedTruth | null;
}

export interface RefinedTruth {
  objects: number;
  first_view_mm: number;
  fused_mm: number;
}

export interface LoadTimings {
  read_ms: number;
  estimate_ms: number;
  embed_ms: number;
  replay_ms: number;
}

/** A robot object as the page draws it. */
export interface ObjectView {
  id: number;
  outline: Px[];
  box_px: BoxArray;
  crop_box_px: BoxArray;
  center_m: Vec3;
  size_m: Vec3;
  shape: [number, number];
  yaw_deg: number;
  visible: number;
}

/** The truth a generated log carries. */
export interface Truth {
  target_name: string;
  target: number;
  expected_object: number | null;
  frame: number;
  pixel: Px | null;
  /** `[name, estimated id]` per object of the scene. */
  objects: [string, number | null][];
  pose_hash: string;
}

/** One robot estimate (core `pipeline::EstimateRecord`). */
export interface EstimateRecord {
  stamp_ns: number;
  ready_ns: number;
  objects: ObjectEstimate[];
  crops: number;
  estimate_ms: number;
  masks_ms: number;
  embed_ms: number;
  frame: string;
  camera_frame: string;
  masks: ObjectMask[];
  /** Robot views fused into it (1: its frame alone). */
  views: number;
}

export interface Superquadric {
  size_m: Vec3;
  shape: [number, number];
  center_m: Vec3;
  /** Quaternion `[x, y, z, w]`, `frame_from_object`. */
  rotation: [number, number, number, number];
}

export interface ObjectEstimate {
  id: number;
  superquadric: Superquadric;
  yaw_rad: number;
  height_m: number;
  points: number;
  rms_m: number;
  iterations: number;
  /** Id of the object this one stands on (a stack split out of one cluster), `null` on the table. */
  supported_by: number | null;
}

export interface ObjectMask {
  id: number;
  box_px: BoxPx;
  crop_box_px: BoxPx;
  closest_m: number;
  silhouette_px: number;
  visible_px: number;
}

/** The replay of a log's recorded gaze (core `pipeline::RunReport`, as `gazepick run --json`). */
export interface RunReport {
  log: string;
  estimates: EstimateRecord[];
  glasses_topic: string;
  gaze_topic: string;
  glasses_frames: number;
  gaze: GazeStats;
  head_oriented_samples: number;
  embedder: string;
  answers: AnswerRecord[];
  skipped: SkippedTrigger[];
  /** The wearer's gaze offset learned by the end of the replay (null: not learning). */
  gaze_offset: OffsetState | null;
  warnings: string[];
}

/** A learned gaze offset (core `glasses::calibration::OffsetState`): [right, up] degrees. */
export interface OffsetState {
  offset_deg: [number, number];
  picks: number;
  prior_deg: [number, number];
}

export interface GazeStats {
  samples: number;
  worn: number;
  inside: number;
  out_of_order: number;
}

export interface TriggerEvent {
  id: number;
  stamp_ns: number;
  fixation_start_ns: number;
  x_px: number;
  y_px: number;
}

export interface SkippedTrigger {
  trigger: TriggerEvent;
  reason: string;
}

export interface Candidate {
  id: number;
  distance: number;
}

export interface TooClose {
  reason: 'too_close';
  margin: number;
}

export interface TooFar {
  reason: 'too_far';
  distance: number;
}

export type Unsure = TooClose | TooFar;

export interface Identified {
  kind: 'identified';
  best: Candidate;
  ranking: Candidate[];
  confidence: number;
  unsure: Unsure | null;
}

export interface NoObjects {
  kind: 'no_objects';
}

export type Outcome = Identified | NoObjects;

/** The chosen object with its shape and pose. */
export interface RobotObject {
  id: number;
  superquadric: Superquadric;
  yaw_rad: number;
  crop_box_px: BoxPx;
}

/** What the robot does with an answer (core `session::Action`). */
export interface PickAction {
  kind: 'pick';
  id: number;
}

export interface AskAction {
  kind: 'ask';
  candidates: number[];
}

export interface NothingAction {
  kind: 'nothing';
}

export type Action = PickAction | AskAction | NothingAction;

/** The session's answer to one trigger (core `session::Answer`). */
export interface Answer {
  trigger: TriggerEvent;
  glasses_crops: number;
  estimate_stamp_ns: number;
  waited_for_estimate: boolean;
  outcome: Outcome;
  object: RobotObject | null;
  /** Calibrated probability that the best candidate is right (null without a model for the embedder). */
  probability: number | null;
  /** Pick when the probability clears the committed threshold, else ask. */
  action: Action;
  /** margin, best_distance, gap, localized, gaze_best, gaze_runner_up (core `matching::confidence`). */
  features: number[] | null;
  /** The learned gaze offset taken out of this trigger's gaze (null: not learning). */
  gaze_offset: OffsetState | null;
  /** Whether this answer updated the offset (a pick with the glasses localised). */
  offset_learned: boolean;
  /** Only with localisation, which the page does not run. */
  localized?: unknown;
  /** What the answer took from the work done on its frames while the dwell ran. */
  reused: Reused;
}

/** Glasses crops whose embedding was ready, and whether the localisation frame's blobs were. */
export interface Reused {
  crops: number;
  blobs: boolean;
}

export interface CropRecord {
  stamp_ns: number;
  gaze_px: Px;
  box_px: BoxArray;
}

export interface AnswerRecord extends Answer {
  crops: CropRecord[];
  compute_ms: number;
  /** Wall time spent ahead on its frames while the dwell ran, ms (not in `compute_ms`). */
  prepared_ms: number;
  waited_ms: number;
}

/** The answer to the visitor's gaze. */
export interface GazeAnswer extends Answer {
  embedder: EmbedderName;
  compute_ms: number;
  crop_box_px: BoxArray;
}

export interface FixationAgreement {
  reference: number;
  detected: number;
  matched: number;
  precision: number;
  recall: number;
  f1: number;
  /** `null` when no fixation matched. */
  onset_error_ms: number | null;
  offset_error_ms: number | null;
}

/** A glasses recording dropped on its own. */
export interface RecordingSummary {
  source: 'neon-native' | 'pupil-cloud';
  files: string[];
  samples: number;
  duration_s: number;
  valid_share: number;
  camera_px: [number, number];
  triggers: TriggerEvent[];
  fixations: FixationAgreement | null;
  /** `[t s, x px, y px]`. */
  trace: [number, number, number][];
}
