"""Arrow schemas of trackwear's Parquet datasets, declared once with units and descriptions.

Each dataset lives under ``OUT/datasets/<name>/route=<route>/run_id=<run_id>/part-0.parquet``
(hive partitioning by ``route`` and ``run_id``). The schema-level metadata carries, per column,
its unit and description as JSON (field-level metadata does not survive a dataset write; schema
metadata does), plus the dataset's name and schema version.

Read with pandas::

    pd.read_parquet("out/datasets/damage", filters=[("route", "=", "demo")])

or DuckDB::

    SELECT * FROM read_parquet('out/datasets/damage/**/*.parquet', hive_partitioning = true)
"""

from __future__ import annotations

import json

import pyarrow as pa

SCHEMA_VERSION = "1"

# name: [(column, arrow type, unit, description), ...]
COLUMNS: dict[str, list[tuple[str, pa.DataType, str, str]]] = {
    "trajectories": [
        ("pattern", pa.string(), "", "service pattern, day type.time band"),
        ("trip", pa.int32(), "", "sample trip number within the pattern"),
        ("time_s", pa.float64(), "s", "time since the train's departure"),
        ("chainage_m", pa.float64(), "m", "chainage of the train's front: metres along its lanes from the start of the first route edge (junction lanes included)"),
        ("speed_m_s", pa.float64(), "m/s", "train speed"),
        ("accel_m_s2", pa.float64(), "m/s^2", "longitudinal acceleration (negative braking)"),
    ],
    "traffic": [  # one row per SUMO sample trip: the background traffic it met
        ("pattern", pa.string(), "", "service pattern, day type.time band"),
        ("trip", pa.int32(), "", "sample trip number within the pattern"),
        ("seed", pa.int32(), "", "traffic seed of the trip"),
        ("vehicles_per_hour", pa.float64(), "veh/h", "the band's background demand ([[sumo.demand]])"),
        ("trip_s", pa.float64(), "s", "the train's trip time, insertion to leaving the route"),
        ("signal_wait_s", pa.float64(), "s", "the train's time standing at signals (off a platform, within 40 m of a stop line)"),
        ("green_ends", pa.int32(), "", "ends of green observed at the route's signalised approaches the train had not passed yet, once the background could have reached them"),
        ("cycle_failure_share", pa.float64(), "", "share of those ends of green that left cars halting on the route movement's approach lanes (a cycle failure); NaN without any"),
        ("residual_queue_veh_per_lane", pa.float64(), "veh", "cars left halting per approach lane as a green ended, the mean; NaN without any"),
        ("saturated", pa.bool_(), "", "cycle_failure_share above pipeline.traffic.SATURATED_FAILURE_SHARE: the band's demand saturates the signals ahead of the train, so its queues grow with the simulated time; null with fewer than 10 ends of green"),
    ],
    "wheel_loads": [
        ("pattern", pa.string(), "", "service pattern"),
        ("strategy", pa.string(), "", "damper strategy"),
        ("seed", pa.int32(), "", "sample trip / road-independent seed"),
        ("segment_id", pa.string(), "", "pavement segment"),
        ("wheel", pa.string(), "", "wheel name car<i>.axle<j>.<left|right>"),
        ("static_load_kn", pa.float64(), "kN", "static wheel load"),
        ("rms_dynamic_load_kn", pa.float64(), "kN", "rms dynamic tyre force over the segment"),
        ("max_dynamic_load_kn", pa.float64(), "kN", "largest dynamic tyre force over the segment"),
        ("dlc", pa.float64(), "", "dynamic load coefficient rms dynamic / static"),
    ],
    "comfort": [
        ("pattern", pa.string(), "", "service pattern"),
        ("strategy", pa.string(), "", "damper strategy"),
        ("seed", pa.int32(), "", "sample trip"),
        ("point", pa.string(), "", "floor point car<i>.<front|rear>_aisle"),
        ("a_w_m_s2", pa.float64(), "m/s^2", "frequency-weighted rms floor acceleration (Wk, eq 3)"),
        ("evdv", pa.float64(), "m/s^1.75", "estimated vibration dose value over the exposure (eq 2)"),
        ("vdv", pa.float64(), "m/s^1.75", "vibration dose value of the trip (eq 1)"),
        ("crest_factor", pa.float64(), "", "peak / rms of the weighted acceleration"),
        ("l_aw_db", pa.float64(), "dB", "weighted vibration level of the seat (eq 4)"),
        ("reaction", pa.string(), "", "comfort reactions of Table 1 that apply, joined by '; '"),
        ("switches_per_s", pa.float64(), "1/s",
         "damper command switches per second of the trip, summed over the train's dampers "
         "(the same on every point of a trip)"),
    ],
    "spectra": [
        ("pattern", pa.string(), "", "service pattern"),
        ("strategy", pa.string(), "", "damper strategy"),
        ("point", pa.string(), "", "floor point"),
        ("band_center_hz", pa.float64(), "Hz", "1/3-octave band centre (exact base-10)"),
        ("band_rms_m_s2", pa.float64(), "m/s^2", "unweighted floor acceleration rms in the band"),
    ],
    "damage": [
        ("strategy", pa.string(), "", "damper strategy"),
        ("segment_id", pa.string(), "", "pavement segment"),
        ("chainage_start_m", pa.float64(), "m", "segment start"),
        ("chainage_end_m", pa.float64(), "m", "segment end"),
        ("horizon_years", pa.int32(), "year", "assessment horizon"),
        ("passes", pa.int64(), "", "train passes over the horizon (eq 8 N)"),
        ("static_load_kn", pa.float64(), "kN", "static axle load P_s (eq 7)"),
        ("dynamic_load_kn", pa.float64(), "kN", "dynamic axle load P_d (eq 7)"),
        ("sigma_v_kpa", pa.float64(), "kPa", "axle load stress (eq 7)"),
        ("delta_p_mm", pa.float64(), "mm",
         "segment headline rut of the row's model: mean over the segment's locations (paper: eq 8 "
         "on the segment's rms loads); NaN where the model gives no rut (concrete slab fatigue)"),
        ("reduction_vs_passive_pct", pa.float64(), "%",
         "100 (1 - value / value of passive), same model, distress, segment, horizon, wander"),
        ("valid", pa.bool_(), "", "the row's result lies inside its model's calibration"),
        ("damage_model", pa.string(), "", "distress model: mepdg, paper-layered or paper"),
        ("distress", pa.string(), "",
         "total_rut, asphalt_rut, granular_rut, subgrade_rut, fatigue_damage, cracking, "
         "delta_granular, delta_subgrade or permanent_deformation"),
        ("value", pa.float64(), "", "segment mean of the distress, in the row's unit"),
        ("unit", pa.string(), "", "unit of value, delta_p_p95 and delta_p_max: mm, - or %"),
        ("delta_p_p95_mm", pa.float64(), "",
         "95th-percentile location of the distress along the segment (row's unit)"),
        ("delta_p_max_mm", pa.float64(), "", "worst location of the distress (row's unit)"),
        ("hotspot_chainage_m", pa.float64(), "m", "chainage of the worst location"),
        ("hotspot_wheel_path", pa.string(), "", "wheel path of the worst location: left or right"),
        ("axle_passes", pa.int64(), "", "axle passes over the horizon (every axle of every pass)"),
        ("esal", pa.float64(), "", "80 kN equivalent single axle loads over the horizon "
                                   "(fourth power, dynamic road-stress factor included)"),
        ("wander_sd_m", pa.float64(), "m", "lateral wander standard deviation (0: guided)"),
        ("validity_note", pa.string(), "", "why the row is outside calibration, else empty"),
    ],
    "hotspots": [
        ("strategy", pa.string(), "", "damper strategy"),
        ("damage_model", pa.string(), "", "distress model"),
        ("distress", pa.string(), "", "the model's headline distress (total_rut, fatigue_damage, ...)"),
        ("horizon_years", pa.int32(), "year", "assessment horizon"),
        ("wander_sd_m", pa.float64(), "m", "lateral wander standard deviation (0: guided)"),
        ("wheel_path", pa.string(), "", "left or right wheel path"),
        ("segment_id", pa.string(), "", "pavement segment"),
        ("chainage_m", pa.float64(), "m", "location (start of the resolution cell)"),
        ("value", pa.float64(), "", "distress at the location, in unit"),
        ("unit", pa.string(), "", "mm, - or %"),
        ("valid", pa.bool_(), "", "inside the model's calibration"),
    ],
    "interventions": [
        ("strategy", pa.string(), "", "damper strategy"),
        ("damage_model", pa.string(), "", "distress model"),
        ("distress", pa.string(), "", "the model's headline distress"),
        ("segment_id", pa.string(), "", "pavement segment"),
        ("wander_sd_m", pa.float64(), "m", "lateral wander standard deviation (0: guided)"),
        ("level", pa.float64(), "", "intervention level, in unit (e.g. 10 and 20 mm rut)"),
        ("unit", pa.string(), "", "unit of level"),
        ("year", pa.float64(), "year",
         "first year the segment's 95th-percentile location reaches the level; NaN when not "
         "reached within the longest horizon or when the result is outside calibration"),
        ("valid", pa.bool_(), "", "the result up to that year is inside the model's calibration"),
        ("note", pa.string(), "", "'outside calibration: ...' or 'not reached within N years'"),
    ],
    "rankings": [
        ("strategy", pa.string(), "", "damper strategy"),
        ("damage_model", pa.string(), "", "distress model"),
        ("distress", pa.string(), "", "the model's headline distress"),
        ("horizon_years", pa.int32(), "year", "assessment horizon"),
        ("wander_sd_m", pa.float64(), "m", "lateral wander standard deviation (0: guided)"),
        ("seed", pa.int32(), "", "sample trip the value is computed from; -1: all seeds"),
        ("route_value", pa.float64(), "",
         "worst segment's 95th-percentile location of the distress along the route"),
        ("unit", pa.string(), "", "unit of route_value"),
        ("valid", pa.bool_(), "", "every segment's result inside the model's calibration"),
    ],
    "sensitivity": [
        ("case", pa.string(), "",
         "base, axle_load_-10pct, axle_load_+10pct, subgrade_modulus_-25pct, "
         "subgrade_modulus_+25pct"),
        ("strategy", pa.string(), "", "damper strategy (passive)"),
        ("damage_model", pa.string(), "", "distress model (the headline one)"),
        ("distress", pa.string(), "", "the model's headline distress"),
        ("horizon_years", pa.int32(), "year", "assessment horizon (the longest)"),
        ("route_value", pa.float64(), "", "worst segment's 95th-percentile location"),
        ("unit", pa.string(), "", "unit of route_value"),
        ("valid", pa.bool_(), "", "inside the model's calibration"),
    ],
    "tuning": [  # trackwear tune: one row per evaluated setting of a law
        ("law", pa.string(), "", "damper strategy whose parameters were set"),
        ("point", pa.int32(), "", "evaluation number within the tuning run"),
        ("source", pa.string(), "",
         "default (the law's untuned parameters), lhs (Latin hypercube) or refineN (local "
         "refinement round N)"),
        ("c_passive", pa.float64(), "N s/m", "passive damping / clipped-hybrid base (NaN: not read)"),
        ("c_min", pa.float64(), "N s/m", "lowest commanded damping (NaN: not read)"),
        ("c_max", pa.float64(), "N s/m", "highest commanded damping (NaN: not read)"),
        ("b1", pa.float64(), "rad/s", "GH-ADD crossover frequency (NaN: not read)"),
        ("b2", pa.float64(), "rad/s", "SH-ADD crossover frequency (NaN: not read)"),
        ("u", pa.float64(), "", "sky-hook weight (NaN: not read)"),
        ("gain", pa.float64(), "N s/m", "gain G (NaN: not read)"),
        ("road_surrogate_n", pa.float64(), "N",
         "surrogate: rms dynamic tyre load over distance, trip-weighted over patterns"),
        ("comfort_surrogate", pa.float64(), "",
         "surrogate: Wk-weighted body acceleration a_w [m/s^2] or VDV [m/s^1.75] (comfort_metric)"),
        ("switches_surrogate_per_s", pa.float64(), "1/s", "surrogate: damper switches per second"),
        ("road_train_n", pa.float64(), "N",
         "train model: mean over wheels of the rms dynamic tyre load (NaN: not verified)"),
        ("comfort_train", pa.float64(), "",
         "train model: mean over the lead car's floor points of a_w or VDV (NaN: not verified)"),
        ("switches_train_per_s", pa.float64(), "1/s", "train model: switches per second, all dampers"),
        ("comfort_metric", pa.string(), "", "a_w (m/s^2), or VDV (m/s^1.75) when the passive crest factor exceeds 9"),
        ("verified", pa.bool_(), "", "the point was also run on the full train model"),
        ("dominated", pa.bool_(), "", "dominated by a point of any law (surrogate objectives)"),
        ("dominated_in_law", pa.bool_(), "", "dominated by a point of the same law"),
        ("role", pa.string(), "",
         "roles joined by ';': knee, best_road, best_comfort of the law's front; front_knee, "
         "front_best_road, front_best_comfort of the front of all laws; empty otherwise"),
    ],
    "runs": [  # route and run_id come from the partition keys
        ("status", pa.string(), "", "succeeded or failed"),
        ("started_at", pa.timestamp("us", tz="UTC"), "", "start time"),
        ("finished_at", pa.timestamp("us", tz="UTC"), "", "end time"),
        ("package_version", pa.string(), "", "trackwear version"),
        ("input_hashes", pa.string(), "", "JSON: input file -> sha256"),
        ("parameters", pa.string(), "", "JSON: run parameters"),
        ("error", pa.string(), "", "error message of a failed run"),
        ("source_hash", pa.string(), "", "sha256 of the models/ and pipeline/ sources"),
        ("git_commit", pa.string(), "", "git HEAD of the code (+dirty), empty outside git"),
    ],
}

PARTITION_COLUMNS = ("route", "run_id")


def schema(name: str) -> pa.Schema:
    """Arrow schema of dataset ``name`` (without the partition columns), with unit metadata."""
    if name not in COLUMNS:
        raise ValueError(f"unknown dataset {name!r}; datasets: {', '.join(COLUMNS)}")
    cols = COLUMNS[name]
    meta = {
        "trackwear.dataset": name,
        "trackwear.schema_version": SCHEMA_VERSION,
        "trackwear.units": json.dumps({c: u for c, _, u, _ in cols}),
        "trackwear.descriptions": json.dumps({c: d for c, _, _, d in cols}),
    }
    return pa.schema([pa.field(c, t) for c, t, _, _ in cols], metadata=meta)


def partitioning_schema() -> pa.Schema:
    """Explicit schema of the hive partition keys (read them back as strings)."""
    return pa.schema([pa.field(c, pa.string()) for c in PARTITION_COLUMNS])


def units(name: str) -> dict[str, str]:
    """Column -> unit of dataset ``name``."""
    return {c: u for c, _, u, _ in COLUMNS[name]}
