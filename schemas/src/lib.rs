//! `corridor-schemas`: every table that crosses a stage boundary, declared once — name, version
//! and columns with type, unit and meaning. The pipeline derives its Polars schemas and input
//! validation from these declarations, and `schemas/TABLES.md` is generated from them (a test
//! keeps it current: `GOLDEN_BLESS=1 cargo test -p corridor-schemas` rewrites it).

#![forbid(unsafe_code)]

/// Logical column type (mapped to Arrow/Polars types by the pipeline).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DType {
    Utf8,
    Bool,
    Int32,
    Int64,
    UInt32,
    UInt64,
    Float64,
}

impl DType {
    /// Name as shown in TABLES.md.
    pub fn name(self) -> &'static str {
        match self {
            DType::Utf8 => "utf8",
            DType::Bool => "bool",
            DType::Int32 => "int32",
            DType::Int64 => "int64",
            DType::UInt32 => "uint32",
            DType::UInt64 => "uint64",
            DType::Float64 => "float64",
        }
    }
}

/// One column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Column {
    pub name: &'static str,
    pub dtype: DType,
    /// SI unit (or "-" for dimensionless, "" for labels).
    pub unit: &'static str,
    pub doc: &'static str,
}

/// One table: a file name stem, a version bumped on any incompatible change, and its columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Table {
    pub name: &'static str,
    pub version: u32,
    pub doc: &'static str,
    pub columns: &'static [Column],
}

impl Table {
    /// The column of that name.
    pub fn column(&self, name: &str) -> Option<&Column> {
        self.columns.iter().find(|c| c.name == name)
    }
    /// Column names in order.
    pub fn names(&self) -> Vec<&'static str> {
        self.columns.iter().map(|c| c.name).collect()
    }
}

const fn col(name: &'static str, dtype: DType, unit: &'static str, doc: &'static str) -> Column {
    Column { name, dtype, unit, doc }
}

use DType::*;

/// Parquet key-value metadata key holding the settings JSON.
pub const META_SETTINGS: &str = "corridor.settings";
/// Key holding `<table>/<version>`.
pub const META_SCHEMA: &str = "corridor.schema";
/// Key holding the digest of the inputs.
pub const META_INPUT_DIGEST: &str = "corridor.input_digest";
/// Key holding the tool version.
pub const META_TOOL_VERSION: &str = "corridor.version";

/// Default fleet-log columns (input).
pub const FLEET_LOG: Table = Table {
    name: "fleet_log",
    version: 1,
    doc: "Fleet speed log (input). Names and units are settings; these are the defaults.",
    columns: &[
        col("vehicle_id", Utf8, "", "Vehicle identifier (or a hive partition `vehicle_id=…`)."),
        col("trip_id", Utf8, "", "Trip identifier; optional: without it a trip ends at a gap > 10 min."),
        col("ts_us", Int64, "µs", "Sample time, µs since the Unix epoch, UTC."),
        col("speed_mps", Float64, "m/s", "Vehicle speed (Float32 accepted)."),
    ],
};

/// Reference cycle (input or output of `corridor corridor`): rows as in VECTO `.vdri`.
pub const REFERENCE_CYCLE: Table = Table {
    name: "reference_cycle",
    version: 1,
    doc: "Reference cycle v_r(s) (thesis 3.2). Row i holds from s_m[i] to the next row; a row with v_ref_mps = 0 is a stop at that point (the truck then drives on at the next positive target speed). Sparse rows (VECTO style) or a uniform grid.",
    columns: &[
        col("s_m", Float64, "m", "Distance from the start, strictly increasing."),
        col("v_ref_mps", Float64, "m/s", "Target speed; 0 at a stop."),
        col("grade", Float64, "-", "Road grade tan α (rise over run), holds to the next row."),
        col("alt_m", Float64, "m", "Altitude; null or NaN everywhere: integrated from the grade."),
        col("stop_s", Float64, "s", "Standing time at a stop (0 elsewhere)."),
    ],
};

/// Driving corridor (output of `corridor corridor`, input of the optimisers).
pub const CORRIDOR: Table = Table {
    name: "corridor",
    version: 1,
    doc: "Driving corridor v_lo(s) ≤ v ≤ v_hi(s) on a uniform distance grid (thesis 3.3.1, eq. 3.3).",
    columns: &[
        col("s_m", Float64, "m", "Distance from the start, uniform grid."),
        col("v_ref_mps", Float64, "m/s", "Reference speed v_r(s); 0 at stops."),
        col("v_lo_mps", Float64, "m/s", "Lower bound v_lo(s)."),
        col("v_hi_mps", Float64, "m/s", "Upper bound v_hi(s)."),
        col("grade", Float64, "-", "Road grade tan α over [s, s + ds)."),
        col("alt_m", Float64, "m", "Altitude."),
        col("section", UInt32, "", "Stop-to-stop section index (a stop ends its section)."),
    ],
};

/// One row per kept deceleration (output of `corridor stats`).
pub const DECELERATIONS: Table = Table {
    name: "decelerations",
    version: 1,
    doc: "One row per kept deceleration: local max → next local min of the filtered speed, 10 % trimmed (thesis §3.3).",
    columns: &[
        col("vehicle_id", Utf8, "", "Vehicle identifier."),
        col("trip_id", Utf8, "", "Trip identifier."),
        col("t_start_us", Int64, "µs", "Time of the local maximum, µs since the Unix epoch, UTC."),
        col("t_end_us", Int64, "µs", "Time of the local minimum."),
        col("t_trim_start_us", Int64, "µs", "Time the speed crosses v1 − trim·(v1 − v2) (trimmed start)."),
        col("t_trim_end_us", Int64, "µs", "Time the speed crosses v2 + trim·(v1 − v2) (trimmed end)."),
        col("v1_mps", Float64, "m/s", "Filtered speed at the local maximum."),
        col("v2_mps", Float64, "m/s", "Filtered speed at the local minimum."),
        col("rate_mps2", Float64, "m/s²", "Deceleration rate over the trimmed part, positive."),
        col("bin1", UInt32, "-", "Start-speed bin: [bin1·w, (bin1+1)·w) km/h; the top bin holds every speed above."),
        col("bin2", UInt32, "-", "End-speed bin."),
        col("is_stop", Bool, "", "bin2 = 0: a deceleration to a stop."),
        col("source_file", Utf8, "", "Input file the deceleration came from."),
    ],
};

/// dµ and Σ per (bin1, bin2) with mergeable sufficient statistics (output of `corridor stats`).
pub const DECELERATION_STATS: Table = Table {
    name: "deceleration_stats",
    version: 1,
    doc: "Deceleration statistics per start/end speed-bin pair: dµ (eq. 3.4), Σ (eq. 3.5) and the sufficient statistics (count, mean, M2, min, max) that merge exactly (Chan et al.).",
    columns: &[
        col("bin1", UInt32, "-", "Start-speed bin index."),
        col("bin2", UInt32, "-", "End-speed bin index."),
        col("v1_lo_kmh", Float64, "km/h", "Lower edge of the start-speed bin."),
        col("v1_hi_kmh", Float64, "km/h", "Upper edge of the start-speed bin (the top bin also holds faster starts)."),
        col("v2_lo_kmh", Float64, "km/h", "Lower edge of the end-speed bin."),
        col("v2_hi_kmh", Float64, "km/h", "Upper edge of the end-speed bin."),
        col("count", UInt64, "-", "Number of decelerations."),
        col("dmu_mps2", Float64, "m/s²", "Mean deceleration rate dµ (also the mean of the sufficient statistics)."),
        col("sigma_mps2", Float64, "m/s²", "Sample standard deviation Σ (ddof 1); NaN when count < 2."),
        col("m2_m2ps4", Float64, "(m/s²)²", "Sum of squared deviations of the rates from their mean (Welford M2)."),
        col("min_rate_mps2", Float64, "m/s²", "Smallest rate."),
        col("max_rate_mps2", Float64, "m/s²", "Largest rate."),
        col("is_stop", Bool, "", "bin2 = 0: decelerations to a stop (thesis fig. 3.6)."),
    ],
};

/// Resampled and filtered speed of every used segment (`corridor stats --emit-filtered`).
pub const FILTERED: Table = Table {
    name: "filtered",
    version: 1,
    doc: "Resampled speed and its 1 Hz zero-phase Butterworth filtering for every used segment, so the filter can be checked from outside.",
    columns: &[
        col("vehicle_id", Utf8, "", "Vehicle identifier."),
        col("trip_id", Utf8, "", "Trip identifier."),
        col("segment", UInt32, "-", "Segment number within the trip (0-based, among used segments)."),
        col("ts_us", Int64, "µs", "Sample time on the segment's uniform grid, µs since the Unix epoch, UTC."),
        col("speed_mps", Float64, "m/s", "Resampled (unfiltered) speed."),
        col("speed_filtered_mps", Float64, "m/s", "Filtered speed (equal to speed_mps when the segment was used unfiltered)."),
        col("filtered", Bool, "", "false when the cut-off was at or above the segment's Nyquist frequency."),
    ],
};

/// One input of `manifest.json` (JSON, not Parquet: the objects of its `inputs` array; the
/// run totals have the same `counts`).
pub const MANIFEST_INPUT: Table = Table {
    name: "manifest_input",
    version: 1,
    doc: "One entry of `manifest.json` `inputs` (JSON). Every input file is listed; `counts` holds the summary counts below plus `detail` (per-stage counts).",
    columns: &[
        col("path", Utf8, "", "Input file as given or discovered."),
        col("format", Utf8, "", "`parquet` or `mcap`."),
        col("status", Utf8, "", "`ok` (used) or `rejected` (not used)."),
        col("reason", Utf8, "", "Why the file was rejected; null when ok."),
        col("warnings", Utf8, "", "List of problems that did not stop the file from being used."),
        col("counts.rows", UInt64, "-", "Rows (Parquet) or messages (MCAP) read."),
        col("counts.rows_time_null", UInt64, "-", "Rows dropped at ingest because their time was null."),
        col("counts.trips", UInt64, "-", "Trips (vehicle_id, trip_id)."),
        col("counts.trips_unused", UInt64, "-", "Trips without a usable segment."),
        col("counts.samples", UInt64, "-", "Samples handed to the chapter 3 stages."),
        col("counts.samples_invalid", UInt64, "-", "Samples dropped as NaN, negative or above max_speed_mps."),
        col("counts.samples_duplicate_ts", UInt64, "-", "Samples dropped for a duplicated timestamp (first kept)."),
        col("counts.samples_out_of_order", UInt64, "-", "Samples out of time order (sorted)."),
        col("counts.segments", UInt64, "-", "Segments kept by segmentation."),
        col("counts.segments_used", UInt64, "-", "Segments that reached detection."),
        col("counts.segments_dropped", UInt64, "-", "Segments dropped (too short, irregular, too short for the filter)."),
        col("counts.segments_unfiltered", UInt64, "-", "Segments used unfiltered (cut-off ≥ Nyquist)."),
        col("counts.decelerations_kept", UInt64, "-", "Decelerations in the statistics."),
        col("counts.decelerations_discarded", UInt64, "-", "Map reason → count: same_bin, adjacent_bin, zero_duration."),
        col("counts.detail", Utf8, "", "Per-stage counts (segment, filter, detect) as written by the chapter 3 stages."),
    ],
};

/// Forward-simulation trajectory of `corridor simulate` (`trajectory.parquet`): one row per
/// distance node; controls are those of the step that starts at the node.
pub const SIM_TRAJECTORY: Table = Table {
    name: "sim_trajectory",
    version: 1,
    doc: "Forward simulation (`corridor simulate`): state per distance node, controls of the step from it.",
    columns: &[
        col("s_m", Float64, "m", "Distance from the start."),
        col("t_s", Float64, "s", "Time from the start (stop times included)."),
        col("v_mps", Float64, "m/s", "Simulated speed."),
        col("v_target_mps", Float64, "m/s", "Reference driver's target speed (cycle speed with deceleration envelopes, 0 at stops)."),
        col("grade", Float64, "-", "Road grade of the step, rise over run."),
        col("alt_m", Float64, "m", "Altitude relative to the start."),
        col("gear", UInt32, "", "Gear of the step (0 = neutral)."),
        col("mode", Utf8, "", "neutral | gear | launch (clutch slipping) | shift (τ_g, no fuel) | force (chapter 4 model)."),
        col("engine_speed_rpm", Float64, "1/min", "Engine speed at the node."),
        col("t_fw_nm", Float64, "N·m", "Flywheel torque of the step (force-only vehicles: tractive force in N)."),
        col("f_traction_n", Float64, "N", "Driveline force at the wheels (negative: engine braking)."),
        col("f_brake_n", Float64, "N", "Service brake force (magnitude)."),
        col("fuel_g", Float64, "g", "Cumulative fuel at the node."),
    ],
};

/// `trajectory.parquet` of `corridor optimize dp` (one per scenario).
pub const DP_TRAJECTORY: Table = Table {
    name: "dp_trajectory",
    version: 1,
    doc: "Fuel-optimal DP trajectory (`corridor optimize dp`, thesis chapter 5): state per stage, controls of the stage from it.",
    columns: &[
        col("s_m", Float64, "m", "Distance from the start (stage position)."),
        col("t_s", Float64, "s", "Time from the start (eq. 5.18)."),
        col("v_mps", Float64, "m/s", "Speed at the stage."),
        col("gear", UInt32, "", "Gear of the stage (0 = neutral)."),
        col("mode", Utf8, "", "Control of the stage: gear | coast_neutral | coast_gear | shift | end."),
        col("engine_speed_rpm", Float64, "1/min", "Engine speed."),
        col("engine_speed_radps", Float64, "rad/s", "Engine speed."),
        col("flywheel_torque_nm", Float64, "N·m", "Flywheel torque of the stage."),
        col("brake_force_n", Float64, "N", "Service brake force of the stage."),
        col("fuel_rate_gps", Float64, "g/s", "Fuel rate of the stage."),
        col("fuel_g", Float64, "g", "Cumulative fuel at the stage."),
    ],
};

/// `savings.parquet` of `corridor optimize dp`: one row per scenario (thesis table 5.2).
pub const DP_SAVINGS: Table = Table {
    name: "dp_savings",
    version: 1,
    doc: "DP scenario study (`corridor optimize dp`, thesis table 5.2 and figure 5.8): one row per scenario, savings at equal trip time against the benchmark.",
    columns: &[
        col("dv_kmh", Float64, "km/h", "Corridor width v∆."),
        col("nsigma", Float64, "-", "Corridor deceleration width nΣ."),
        col("neutral", Bool, "", "Coasting in neutral allowed."),
        col("benchmark", Bool, "", "This row is the benchmark (narrow corridor, no neutral)."),
        col("status", Utf8, "", "solved | infeasible | time_not_matched."),
        col("infeasible_at_m", Float64, "m", "Where the corridor cannot be followed (NaN when solved)."),
        col("fuel_g", Float64, "g", "Fuel of the optimal trajectory."),
        col("fuel_l_per_100km", Float64, "l/100 km", "Fuel per distance."),
        col("trip_time_s", Float64, "s", "Trip time."),
        col("distance_m", Float64, "m", "Distance."),
        col("beta", Float64, "g/s", "Time weight β (benchmark: given; others: root search)."),
        col("beta_iterations", UInt32, "", "DP solves of the β search."),
        col("time_error_pct", Float64, "%", "Relative trip time error against the benchmark."),
        col("savings_pct", Float64, "%", "Fuel saved against the benchmark."),
        col("dp_cost", Float64, "g", "DP objective Σ m_f + β t."),
        col("neutral_share", Float64, "-", "Share of distance coasting in neutral."),
        col("gear_coast_share", Float64, "-", "Share of distance coasting with gear engaged."),
        col("gear_changes", UInt32, "", "Number of gear changes."),
        col("solve_time_s", Float64, "s", "Wall-clock time of all DP solves of the scenario."),
        col("n_states", UInt64, "", "States of the DP grid."),
        col("sim_fuel_g", Float64, "g", "Fuel of the forward simulator re-running the plan."),
        col("energy_traction_j", Float64, "J", "Forward simulator: traction energy (figure 5.8)."),
        col("energy_air_j", Float64, "J", "Air drag loss."),
        col("energy_rolling_j", Float64, "J", "Rolling resistance loss."),
        col("energy_grade_j", Float64, "J", "Net grade energy."),
        col("energy_braking_j", Float64, "J", "Service brake loss."),
        col("energy_engine_drag_j", Float64, "J", "Engine drag loss."),
        col("energy_gearbox_j", Float64, "J", "Gearbox loss."),
        col("energy_axle_j", Float64, "J", "Axle loss."),
        col("energy_idle_j", Float64, "J", "Idle (fuel energy while idling)."),
        col("energy_gear_change_j", Float64, "J", "Gear change loss."),
        col("energy_fuel_j", Float64, "J", "Fuel energy."),
        col("energy_combustion_j", Float64, "J", "Combustion loss."),
    ],
};

/// Per-horizon results of `corridor optimize mpc` (thesis 4.5.2, figures 4.7/4.8).
pub const MPC_SAVINGS: Table = Table {
    name: "mpc_savings",
    version: 1,
    doc: "One row per MPC prediction horizon: closed-loop energy, trip time and solver statistics, normalised by the offline optimum at the same trip time.",
    columns: &[
        col("horizon_m", Float64, "m", "Prediction horizon (N_H = horizon / 20 m steps)."),
        col("regen", Bool, "", "Regenerative braking (4.44, 4.45) in controller and plant."),
        col("energy_net_j", Float64, "J", "Tractive energy minus regenerated energy on the plant."),
        col("energy_in_j", Float64, "J", "Tractive energy ∫F_t ds."),
        col("energy_regen_j", Float64, "J", "Regenerated energy γ_r ∫|F_br| ds."),
        col("trip_time_s", Float64, "s", "Driving time (stop dwell times excluded)."),
        col("rel_to_optimum", Float64, "-", "energy_net_j over the offline optimum's net energy at the same trip time."),
        col("optimum_energy_net_j", Float64, "J", "The offline optimum's net energy at this trip time (interpolated over its β sweep)."),
        col("optimum_interpolated", Bool, "", "False when the trip time lies outside the offline sweep (extrapolated)."),
        col("rel_to_pmp", Float64, "-", "energy_net_j over the PMP's net energy at the same trip time (`--pmp-reference`; NaN without)."),
        col("pmp_energy_net_j", Float64, "J", "The PMP's net energy at this trip time, interpolated over the same β sweep (`--pmp-reference`; NaN without)."),
        col("pmp_interpolated", Bool, "", "False when the trip time lies outside the PMP's sweep or without `--pmp-reference`."),
        col("loss_air_j", Float64, "J", "Air-resistance losses ∫|F_a| ds (4.3)."),
        col("loss_roll_j", Float64, "J", "Rolling-resistance losses ∫|F_r| ds (4.4)."),
        col("loss_brake_j", Float64, "J", "Braking losses ∫|F_bl| + (1 − γ_r)|F_br| ds."),
        col("beta_w", Float64, "W", "Time weight β of (4.12)."),
        col("n_h", UInt32, "-", "Horizon in steps."),
        col("solve_ms_median", Float64, "ms", "Median per-step QP update + solve wall time."),
        col("solve_ms_p99", Float64, "ms", "99th percentile (nearest rank) of the per-step time."),
        col("solve_ms_max", Float64, "ms", "Largest per-step time (includes the one build)."),
        col("iterations_median", Float64, "-", "Median interior-point iterations per step."),
        col("iterations_max", UInt32, "-", "Most interior-point iterations of a step."),
        col("violations", UInt32, "-", "Nodes whose speed is outside the corridor by more than the tolerance (0.1 km/h)."),
        col("violation_max_over_kmh", Float64, "km/h", "Largest speed above v_hi at a node."),
        col("violation_max_under_kmh", Float64, "km/h", "Largest speed below v_lo at a node."),
        col("violation_distance_m", Float64, "m", "Distance driven outside the corridor (1 m resolution)."),
        col("fallbacks", UInt32, "-", "Steps whose QP was not solved and that used the documented fallback control."),
        col("soft_steps", UInt32, "-", "Steps whose QP needed its soft corridor bounds (planned excursion above 0.01 km/h)."),
        col("slack_max_kmh", Float64, "km/h", "Largest excursion outside the corridor a QP planned through its slacks."),
        col("violation_max_in_step_kmh", Float64, "km/h", "Largest excursion between two nodes (1 m resolution; corridor kinks inside a 20 m step)."),
        col("dwell_time_s", Float64, "s", "Stop dwell time of the cycle (not part of trip_time_s)."),
        col("qp_builds", UInt32, "-", "Clarabel solver builds (1 when the update path works)."),
        col("qp_updates", UInt32, "-", "In-place data updates (update_P/q/A/b)."),
        col("wall_s", Float64, "s", "Wall time of the closed loop."),
        col("realtime_factor", Float64, "-", "Seconds driven per second of computation (trip_time_s / wall_s)."),
    ],
};

/// One MPC closed-loop run over a cycle, per grid node.
pub const MPC_TRAJECTORY: Table = Table {
    name: "mpc_trajectory",
    version: 1,
    doc: "Closed-loop MPC trajectory on its 20 m grid (stops are nodes). Per-step columns belong to the step starting at the node (null on the last node).",
    columns: &[
        col("s_m", Float64, "m", "Position of the node."),
        col("t_s", Float64, "s", "Driving time at the node."),
        col("v_mps", Float64, "m/s", "Plant speed at the node (arrival speed at a stop)."),
        col("v_lo_mps", Float64, "m/s", "Corridor lower bound."),
        col("v_hi_mps", Float64, "m/s", "Corridor upper bound."),
        col("v_ref_mps", Float64, "m/s", "Reference speed holding from the node."),
        col("alt_m", Float64, "m", "Altitude."),
        col("f_t_n", Float64, "N", "Mean tractive force the plant applied over the step."),
        col("f_b_n", Float64, "N", "Mean braking force applied (≤ 0)."),
        col("f_br_n", Float64, "N", "Regenerative part of it (≤ 0)."),
        col("f_t_cmd_n", Float64, "N", "Commanded tractive force (QP first control or fallback)."),
        col("f_b_cmd_n", Float64, "N", "Commanded braking force."),
        col("status", Utf8, "", "solved | almost_solved | fallback:<Clarabel status>."),
        col("iterations", UInt32, "-", "Interior-point iterations."),
        col("solve_ms", Float64, "ms", "QP update + solve wall time."),
        col("slack_kmh", Float64, "km/h", "Largest excursion the step's QP planned through its soft bounds (0 when hard-feasible)."),
    ],
};

/// PMP corridor study, one row per corridor and mode (output of `corridor optimize pmp`).
pub const PMP_SAVINGS: Table = Table {
    name: "pmp_savings",
    version: 1,
    doc: "PMP corridor study (thesis 4.5.1): per corridor, energy interpolated to the benchmark's trip time by sweeping β (fig. 4.2); losses normalised by the benchmark's net energy (figs. 4.3, 4.4).",
    columns: &[
        col("dv_kmh", Float64, "km/h", "Corridor half-width v∆."),
        col("nsigma", Float64, "-", "Corridor deceleration spread nΣ."),
        col("regen", Bool, "", "Regenerative braking (γ_r, P_br,max of the preset)."),
        col("benchmark", Bool, "", "The benchmark row (v∆ = 1 km/h, nΣ = 0.5, β per subsection from v_ref, 4.3.8)."),
        col("energy_in_j", Float64, "J", "Traction energy ∫F_t ds."),
        col("energy_regen_j", Float64, "J", "Regenerated energy γ_r ∫|F_br| ds."),
        col("energy_net_j", Float64, "J", "energy_in − energy_regen."),
        col("trip_time_s", Float64, "s", "Driving time (stop dwell excluded); equals the benchmark's by interpolation."),
        col("beta", Float64, "W", "Time weight β (4.12) interpolated to the benchmark's trip time; NaN for the benchmark (per subsection)."),
        col("v_s_kmh", Float64, "km/h", "Stabilisation speed of β by (4.14)."),
        col("savings_pct", Float64, "%", "Net energy saved against the benchmark."),
        col("loss_air_pct", Float64, "%", "Air-drag loss / benchmark net energy."),
        col("loss_roll_pct", Float64, "%", "Rolling loss / benchmark net energy."),
        col("loss_brake_pct", Float64, "%", "Braking loss (friction + unrecovered regeneration) / benchmark net energy."),
        col("energy_in_pct", Float64, "%", "energy_in / benchmark net energy."),
        col("status", Utf8, "", "`solved` when every PMP run used is solved; otherwise the statuses."),
        col("solve_time_s", Float64, "s", "Wall time of the corridor's β sweep."),
        col("sweep_runs", UInt32, "", "PMP solves in the sweep."),
    ],
};

/// PMP trajectory over distance (`<dv>_<nsigma>_<regen|noregen>/trajectory.parquet`).
pub const PMP_TRAJECTORY: Table = Table {
    name: "pmp_trajectory",
    version: 1,
    doc: "Energy-optimal trajectory by PMP (thesis 4.3) on the corridor grid; forces are interval means from the point to the next.",
    columns: &[
        col("s_m", Float64, "m", "Distance."),
        col("t_s", Float64, "s", "Elapsed driving time."),
        col("v_mps", Float64, "m/s", "Speed."),
        col("k_j", Float64, "J", "Kinetic energy K(s)."),
        col("psi", Float64, "-", "Adjoint ψ(s) of (4.22)."),
        col("regime", Utf8, "", "Regime of 4.3.2 on the interval from this point (full_power, partial_power, coasting, partial_regen, full_regen, partial_braking, full_braking)."),
        col("f_t_n", Float64, "N", "Tractive force."),
        col("f_br_n", Float64, "N", "Regenerative braking force (≤ 0)."),
        col("f_bl_n", Float64, "N", "Friction braking force (≤ 0)."),
        col("k_lo_j", Float64, "J", "Corridor lower bound K_l."),
        col("k_hi_j", Float64, "J", "Corridor upper bound K_u."),
        col("section", UInt32, "", "Stop-to-stop section."),
    ],
};

/// Every table in the project, in flow order (for TABLES.md).
pub fn all_tables() -> Vec<&'static Table> {
    vec![&FLEET_LOG, &FILTERED, &DECELERATIONS, &DECELERATION_STATS, &MANIFEST_INPUT, &REFERENCE_CYCLE, &CORRIDOR, &SIM_TRAJECTORY, &DP_TRAJECTORY, &DP_SAVINGS, &MPC_SAVINGS, &MPC_TRAJECTORY, &PMP_SAVINGS, &PMP_TRAJECTORY]
}

/// Renders TABLES.md.
pub fn tables_markdown() -> String {
    let mut out = String::from("# Tables\n\nGenerated from `schemas/src/lib.rs` (do not edit; `GOLDEN_BLESS=1 cargo test -p corridor-schemas` rewrites it).\n");
    for t in all_tables() {
        out.push_str(&format!("\n## `{}` (version {})\n\n{}\n\n| column | type | unit | meaning |\n|---|---|---|---|\n", t.name, t.version, t.doc));
        for c in t.columns {
            out.push_str(&format!("| `{}` | {} | {} | {} |\n", c.name, c.dtype.name(), c.unit, c.doc));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_md_is_current() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("TABLES.md");
        let want = tables_markdown();
        if std::env::var_os("GOLDEN_BLESS").is_some() {
            std::fs::write(&path, &want).unwrap();
        }
        let have = std::fs::read_to_string(&path).unwrap_or_default();
        assert_eq!(have, want, "schemas/TABLES.md is stale: run GOLDEN_BLESS=1 cargo test -p corridor-schemas");
    }

    #[test]
    fn column_names_are_unique_per_table() {
        for t in all_tables() {
            let mut names = t.names();
            names.sort();
            names.dedup();
            assert_eq!(names.len(), t.columns.len(), "duplicate column in {}", t.name);
        }
    }
}
