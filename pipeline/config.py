"""Route configuration (``route.toml``): one schema, as data, and one typed, frozen result.

:data:`SCHEMA` declares every table and key of ``route.toml`` once: its type, unit, default,
bounds or allowed values, and one line of documentation (the reference ``docs/route_toml.md``
is generated from it by :func:`reference_markdown`; a test fails when the file is stale).
:func:`load_route` reads the file with :mod:`tomllib`, checks it against the schema and builds a
nested :class:`RouteConfig`; every stage receives its typed part (``cfg.timetable``,
``cfg.sumo``, ``cfg.vehicle``, ``cfg.road``, ``cfg.segments``), never a path or a dict.

Every error is a :class:`ConfigError` (an :class:`models.errors.InputError`) whose message
names the file, the key path (``segments[2].cbr_class``), the allowed values and the value
found. Unknown keys and tables are errors too, with the nearest valid key
("did you mean dx_m?"): a misspelt key must never be silently ignored.

Plain frozen dataclasses rather than pydantic: the schema is data that also writes the
reference documentation, the messages are ours (file, key path, nearest key), and the
configuration layer does not depend on a library that reaches us only through Prefect.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import difflib
import hashlib
import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from models.errors import InputError
from models.pavement import CBR_B
from models.road import ISO8608_GD0
from pipeline.service_day import WEEKDAYS, DayType, TimeBand, parse_time

__all__ = [
    "SCHEMA",
    "VEHICLE_PRESETS",
    "ConfigError",
    "ControlConfig",
    "DayType",
    "DemandBand",
    "RoadConfig",
    "RouteConfig",
    "ScheduleConfig",
    "Segment",
    "SumoConfig",
    "TimeBand",
    "TimetableConfig",
    "TrainVehicleType",
    "VehicleConfig",
    "load_route",
    "reference_markdown",
]

NAME_RE = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
REQUIRED = object()
"""Default of a key that must be given."""


class ConfigError(InputError):
    """A route configuration that cannot be used; the message names file and key path."""


# ---------------------------------------------------------------------------------------------
# The schema as data

@dataclass(frozen=True)
class Key:
    """One key of ``route.toml``.

    ``kind`` is one of ``str``, ``name`` (letters, digits, '-', '_'), ``int``, ``float``,
    ``bool``, ``date``, ``time`` (HH:MM:SS), ``file`` (a path relative to route.toml that must
    exist), ``str-list``, ``int-list``, ``cron``. ``low``/``high`` bound numbers (and each item
    of ``int-list``); ``low_open``/``high_open`` make the bound strict. ``choices`` lists the
    allowed values of a ``str`` or of each item of a ``str-list``.
    """

    name: str
    kind: str
    doc: str
    unit: str = ""
    default: Any = REQUIRED
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] = ()

    @property
    def required(self) -> bool:
        return self.default is REQUIRED


@dataclass(frozen=True)
class Table:
    """A table (``[name]``) or an array of tables (``[[name]]``, ``array=True``)."""

    name: str
    doc: str
    items: tuple[Key | Table, ...]
    array: bool = False
    required: bool = True
    min_items: int = 0

    def item(self, name: str) -> Key | Table | None:
        for it in self.items:
            if it.name == name:
                return it
        return None


def _strategy_names() -> tuple[str, ...]:
    from models.control import STRATEGIES

    return STRATEGIES


TRAIN_VEHICLE_KEYS = (
    Key("length_m", "float", "overall length (CRRC ART 3 cars: 31.64 m)", "m", 31.64, 0, None, True),
    Key("width_m", "float", "body width", "m", 2.65, 0, None, True),
    Key("mass_kg", "float", "mass given to SUMO; default (and it must equal) the [vehicle] mass",
        "kg", None, 0, None, True),
    Key("max_speed_m_s", "float", "top speed (70 km/h)", "m/s", 70.0 / 3.6, 0, None, True),
    Key("accel_m_s2", "float", "maximum service acceleration", "m/s^2", 1.0, 0, None, True),
    Key("decel_m_s2", "float", "service braking", "m/s^2", 1.2, 0, None, True),
    Key("emergency_decel_m_s2", "float", "emergency braking, >= decel_m_s2", "m/s^2", 2.5, 0,
        None, True),
    Key("min_gap_m", "float", "standstill gap to the vehicle ahead", "m", 2.5, 0, None, True),
    Key("tau_s", "float", "desired time headway", "s", 1.0, 0, None, True),
    Key("sigma", "float", "Krauss driver imperfection (0: assisted driving)", "", 0.0, 0, 1),
)

DAMAGE_MODELS = ("mepdg", "paper-layered", "paper")
"""Distress models a route can run (:mod:`models.distress`)."""

BACKGROUND_MODELS = ("arterial", "random", "routes")
"""Background traffic models of ``[sumo] background`` (:mod:`pipeline.demand`)."""

TRAIN_ENTRIES = ("moving", "standing")
"""How the train enters the route (``[sumo] train_entry``, :func:`pipeline.demand.routes_xml`):
at the highest safe speed, or from rest."""

VEHICLE_PRESETS = ("paper",)
"""Presets of ``[vehicle] preset``: ``paper`` is :meth:`models.train.TrainParams.from_paper`."""

VEHICLE_OVERRIDES = (
    Key("track_m", "float", "wheel track (and spring/damper spacing); default the preset's", "m",
        None, 0, None, True),
    Key("k_suspension", "float", "suspension stiffness per corner; default the preset's", "N/m",
        None, 0, None, True),
    Key("k_tyre", "float", "tyre stiffness per wheel; default the preset's", "N/m", None, 0,
        None, True),
    Key("c_passive", "float", "passive damping per corner; default the preset's", "N s/m", None,
        0),
    Key("c_min", "float", "semi-active damping lower limit per corner; default the preset's",
        "N s/m", None, 0),
    Key("c_max", "float", "semi-active damping upper limit per corner; default the preset's",
        "N s/m", None, 0),
    Key("tyre_radius_m", "float", "hub height above the road; default the preset's", "m", None,
        0, None, True),
)

TYRE_KEYS = (
    Key("tyre_pressure_pa", "float",
        "tyre inflation = contact pressure of every wheel (assumed: 850 kPa, a bus tyre's)", "Pa",
        850e3, 0, None, True),
    Key("tyre_layout", "str", "tyres per wheel position: single or dual", "", "single",
        choices=("single", "dual")),
    Key("dual_spacing_m", "float", "centre spacing of a dual (tyre_layout = dual)", "m", None, 0,
        None, True),
)

STRUCTURE_LAYER_KEYS = (
    Key("material", "str", "material family: selects the distress law of the layer", "",
        REQUIRED, choices=("asphalt", "concrete", "cement-treated", "granular", "subgrade")),
    Key("thickness_m", "float", "thickness; leave out for the last layer (the half-space)", "m",
        None, 0, None, True),
    Key("modulus_pa", "float", "Young's (resilient) modulus", "Pa", REQUIRED, 0, None, True),
    Key("poisson", "float", "Poisson's ratio", "", REQUIRED, 0, 0.5, True, True),
    Key("moisture_content_pct", "float", "moisture by weight of an unbound layer (MEPDG)", "%",
        None, 0, 100, True, True),
    Key("modulus_of_rupture_pa", "float", "flexural strength of concrete (28 days)", "Pa", None,
        0, None, True),
    Key("temperature_c", "float", "asphalt layer temperature (MEPDG)", "degC", None, -60, 90,
        True, True),
    Key("temperature_monthly_c", "float-list", "asphalt temperature January..December (12)",
        "degC", None, -60, 90, True, True),
)

SCHEMA = Table("", "route.toml", (
    Table("route", "the route's identity", (
        Key("name", "name", "route name: dataset partitions, cache files, deployment name"),
        Key("title", "str", "title of the report (default the name)", default=None),
        Key("description", "str", "free text for readers of the file", default=""),
    )),
    Table("timetable", "the GTFS feed and how its trips become service patterns and passes", (
        Key("gtfs", "file", "GTFS feed: a folder or a .zip, relative to route.toml"),
        Key("route_id", "str", "GTFS route_id of the line"),
        Key("direction_id", "int", "GTFS direction_id of the assessed direction", "", REQUIRED,
            0, 1),
        Key("start_date", "date", "first service date of the horizons (YYYY-MM-DD)"),
        Key("horizons_years", "int-list", "assessment horizons; N years = N x 365 service dates",
            "year", [1, 5, 10], 1),
        Key("annual_growth", "float", "trips grow by (1 + g)^k in year k", "1/year", 0.0, -0.5,
            1.0, True, True),
        Table("day_types", "service dates grouped by weekday (a weekday in at most one)", (
            Key("name", "name", "day type name"),
            Key("weekdays", "str-list", "weekdays of the day type", choices=WEEKDAYS),
        ), array=True, min_items=1),
        Table("time_bands", "parts of the service day, in order, not overlapping", (
            Key("name", "name", "band name"),
            Key("start", "time", "start (HH:MM:SS, may exceed 24:00:00)"),
            Key("end", "time", "end, after start (HH:MM:SS)"),
        ), array=True, min_items=1),
    )),
    Table("sumo", "the SUMO network, the train as a SUMO vehicle and background traffic", (
        Key("net", "file", "a built SUMO network (.net.xml or .net.xml.gz, e.g. from OSM by "
            "netconvert); instead of nodes/edges", default=None),
        Key("nodes", "file", "plain-XML nodes file (netconvert --node-files); with edges, "
            "instead of net", default=None),
        Key("edges", "file", "plain-XML edges file (netconvert --edge-files)", default=None),
        Key("additional", "file", "additional file with the <busStop>s, ids = GTFS stop_ids"),
        Key("connections", "file", "plain-XML connections file (optional, with nodes/edges)",
            default=None),
        Key("tll", "file", "plain-XML traffic-light programs (optional, with nodes/edges)",
            default=None),
        Key("route_edges", "str-list", "SUMO edge ids the train drives, first to last"),
        Key("step_length_s", "float", "SUMO simulation step", "s", 0.5, 0, 5, True),
        Key("sample_trips", "int", "sample trips (seeds) per service pattern", "", 3, 1, 1000),
        Key("warmup_s", "float", "background traffic runs this long before the train's window",
            "s", 300.0, 0),
        Key("depart_window_s", "float", "train departs U(0, window) after the warm-up", "s",
            90.0, 0),
        Key("train_entry", "str", "how the train enters the route at its first edge: moving "
            "(at the highest speed SUMO finds safe there, for the traffic ahead and the first "
            "stop: a route that is a section of the line) or standing (from rest: a route that "
            "begins where the trains start, a terminus)", "", "moving",
            choices=TRAIN_ENTRIES),
        Key("max_trip_s", "float", "a trip longer than this is reported as stuck", "s", 1800.0,
            0, None, True),
        Key("section_m", "float", "simulate each trip in sections of about this length, cut "
            "at served stops, each a SUMO simulation with the arterial traffic of its own "
            "stretch (section_overlap_m more at each end): SUMO's cost then grows with the "
            "route's length, not its square. The same trips as one simulation while the "
            "corridor passes its demand; at demands its junctions cannot pass, each section's "
            "ends let the whole demand in, and its queues grow with warmup_s (docs/new_route.md)."
            " 0: the whole route in one simulation; background arterial only", "m", 0.0, 0),
        Key("section_overlap_m", "float", "with section_m: a section's background traffic "
            "extends this far beyond its two ends (the queues and platoons of the junctions "
            "next to it)", "m", 1000.0, 0),
        Key("max_signal_wait_s", "float", "a signal holding the train longer than this is an "
            "error of validate's smoke run (the network's signal plan)", "s", 180.0, 0, None,
            True),
        Key("background", "str", "background traffic model: arterial (the corridor's two ends "
            "and cross streets), random (SUMO randomTrips + duarouter, passenger class), routes "
            "(your own .rou.xml per band); default arterial for nodes/edges, random for net",
            "", None, choices=BACKGROUND_MODELS),
        Key("cross_street_share", "float",
            "background arterial: each cross street adds this share of the demand, and as large a "
            "share turns off at its junction", "", 0.1, 0),
        Key("fringe_factor", "float", "background random: weight of trips starting and ending "
            "at the network's fringe (randomTrips --fringe-factor)", "", 5.0, 1),
        Table("train", "the train as a SUMO vehicle type (Krauss)", TRAIN_VEHICLE_KEYS,
              required=False),
        Table("demand", "background traffic per day type and band", (
            Key("day_type", "str", "a [[timetable.day_types]] name"),
            Key("band", "str", "a [[timetable.time_bands]] name"),
            Key("vehicles_per_hour", "float",
                "arterial: cars entering at each of the corridor's two ends; random: car trips "
                "started per hour in the whole network", "veh/h", None, 0),
            Key("routes", "file", "background routes: a SUMO .rou.xml (vehicles, flows) for "
                "the simulation's [0, warmup + window + 2 x max_trip] s", default=None),
        ), array=True, required=False),
    )),
    Table("vehicle", "the multibody train simulated on the road", (
        Key("preset", "str", "parameter set: paper = Table 2 of the paper (3 cars)", "", "paper",
            choices=VEHICLE_PRESETS),
        *VEHICLE_OVERRIDES,
        *TYRE_KEYS,
    ), required=False),
    Table("structures", "named pavement structures that segments refer to (layered models)", (
        Key("name", "name", "structure name, referred to by segments[].pavement"),
        Key("source", "str", "where the values come from", default=""),
        Table("layers", "layers top down; the last is the subgrade half-space",
              STRUCTURE_LAYER_KEYS, array=True, min_items=2),
    ), array=True, required=False),
    Table("road", "the route's road profile, fixed so every pass meets the same spots", (
        Key("seed", "int", "seed of the generated ISO 8608 profile", "", 0, 0),
        Key("dx_m", "float", "profile sample spacing", "m", 0.05, 0.005, 0.5),
        Key("profile_csv", "file", "measured profile: columns chainage_m, left_m, right_m",
            default=None),
    ), required=False),
    Table("segments", "pavement segments by chainage, contiguous from 0 to the route's end", (
        Key("id", "name", "segment id (unique)"),
        Key("chainage_start_m", "float", "start chainage (the first is 0)", "m", REQUIRED, 0),
        Key("chainage_end_m", "float", "end chainage, > start; the last = the route length",
            "m", REQUIRED, 0),
        Key("structure", "str", "description of the pavement structure", default=""),
        Key("pavement", "name", "a [[structures]] name: the layered structure of the segment",
            default=None),
        Key("slab_thickness_m", "float", "slab thickness h of eq 6", "m", REQUIRED, 0, None, True),
        Key("stiffness_radius_m", "float", "relative stiffness radius r of eq 6", "m", REQUIRED,
            0, None, True),
        Key("cbr_class", "str", "granular-layer CBR class [%] selecting B of eq 5", "", None,
            choices=tuple(CBR_B)),
        Key("b", "float", "B of eq 5 directly (default from cbr_class)", "1/kPa", None, 0, None,
            True),
        Key("road_class", "str", "ISO 8608 roughness class of the segment", "", REQUIRED,
            choices=tuple(ISO8608_GD0)),
    ), array=True, min_items=1),
    Table("damage", "the distress models and how damage is resolved along the wheel paths", (
        Key("models", "str-list", "distress models to run", "", list(DAMAGE_MODELS),
            choices=DAMAGE_MODELS),
        Key("headline", "str", "the model the report leads with and ranks by", "", "mepdg",
            choices=DAMAGE_MODELS),
        Key("rut_levels_mm", "float-list", "rut intervention levels (10-20 mm: warning and "
            "intervention, SAPEM / Austroads practice)", "mm", [10.0, 20.0], 0, None, True),
        Key("cracking_level_pct", "float", "concrete slab cracking level (Pavement ME limit "
            "for non-interstate routes: 15 %)", "%", 15.0, 0, 100, True),
        Key("resolution_m", "float", "wheel-path resolution of loads and damage", "m", 1.0, 0.1,
            1.0),
        Key("wander_sd_m", "float", "lateral wander standard deviation of the route's vehicle "
            "(0: guided)", "m", 0.0, 0, 1.0),
        Key("compare_wander_sd_m", "float", "wander of the comparison with human-driven "
            "traffic (VTI 892A: 0.14-0.43 m); 0 leaves the comparison out", "m", 0.25, 0, 1.0),
    ), required=False),
    Table("control", "how the semi-active dampers are realised (route runs; `trackwear paper` "
          "keeps the paper's ideal damper)", (
        Key("damper_time_constant_s", "float", "first-order lag between command and delivered "
            "damping (MR dampers 10-25 ms, Koo et al. 2004; 0: the ideal damper)", "s", 0.010,
            0, 0.2),
        Key("min_dwell_s", "float", "minimum time between two switches of a damper's command "
            "(assumed: one time constant; 0: none)", "s", 0.010, 0, 1.0),
        Key("sample_rate_hz", "float", "controller sample rate (zero-order hold)", "Hz", 1000.0,
            0, 1000.0, True),
        Table("laws", "one law's own parameters, tuned for this route (`trackwear tune` writes "
              "this table); a key left out keeps the vehicle's value", (
            Key("strategy", "str", "the damper strategy these parameters are for", "", REQUIRED,
                choices=_strategy_names()),
            Key("c_passive", "float", "passive damping; the base damping of clipped-hybrid",
                "N s/m", None, 0),
            Key("c_min", "float", "lowest damping the law commands (inside the vehicle's "
                "c_min..c_max)", "N s/m", None, 0),
            Key("c_max", "float", "highest damping the law commands (inside the vehicle's "
                "c_min..c_max)", "N s/m", None, 0),
            Key("b1", "float", "GH-ADD crossover frequency (eq 40; default 2 pi w4)", "rad/s",
                None, 0, None, True),
            Key("b2", "float", "SH-ADD crossover frequency (eq 36; default 2 pi w1)", "rad/s",
                None, 0, None, True),
            Key("u", "float", "sky-hook weight of mixed-sh-gh and clipped-hybrid (default 0.3)",
                "", None, 0, 1),
            Key("gain", "float", "gain G of mixed-sh-gh and clipped-hybrid (default the "
                "vehicle's c_max)", "N s/m", None, 0),
        ), array=True, required=False),
    ), required=False),
    Table("schedule", "the nightly scheduled run (trackwear serve)", (
        Key("cron", "cron", "5-field cron expression", "", "30 1 * * *"),
        Key("timezone", "str", "time zone of the cron expression", "", "UTC"),
    ), required=False),
))
"""Every table and key of ``route.toml``."""


# ---------------------------------------------------------------------------------------------
# The typed configuration

@dataclass(frozen=True)
class TrainVehicleType:
    """SUMO vehicle type of the virtual rail train (CRRC ART, three cars); SI units.

    Defaults: 31.64 m long (CRRC, People's Daily 2019-03-05), 2.65 m wide, 51 t fully loaded,
    70 km/h top speed; service acceleration 1.0 m/s^2 and braking 1.2 m/s^2 (typical tram
    values, no CRRC datasheet at hand), emergency braking 2.5 m/s^2; SUMO's default gap (2.5 m)
    and headway (1 s); driver imperfection 0 (guided, assisted driving). See
    :mod:`pipeline.traffic` for how SUMO uses them.
    """

    length_m: float = 31.64
    width_m: float = 2.65
    mass_kg: float = 51_000.0
    max_speed_m_s: float = 70.0 / 3.6
    accel_m_s2: float = 1.0
    decel_m_s2: float = 1.2
    emergency_decel_m_s2: float = 2.5
    min_gap_m: float = 2.5
    tau_s: float = 1.0
    sigma: float = 0.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise ConfigError(f"train.{f.name} must be a finite number, got {value!r}")
            if f.name == "sigma":
                if not 0.0 <= value <= 1.0:
                    raise ConfigError(f"train.sigma must be in [0, 1], got {value!r}")
            elif value <= 0:
                raise ConfigError(f"train.{f.name} must be > 0, got {value!r}")
        if self.emergency_decel_m_s2 < self.decel_m_s2:
            raise ConfigError(
                f"train.emergency_decel_m_s2 ({self.emergency_decel_m_s2}) must be >= "
                f"train.decel_m_s2 ({self.decel_m_s2})")

    @classmethod
    def from_crrc_art(cls) -> TrainVehicleType:
        """The three-car CRRC ART, fully loaded (the defaults)."""
        return cls()


@dataclass(frozen=True)
class DemandBand:
    """Background traffic of one day type and time band.

    ``vehicles_per_hour`` [veh/h] is read by the ``arterial`` model (cars entering at each of
    the corridor's two ends) and the ``random`` model (car trips started per hour in the whole
    network); ``routes`` is the user's own route file of the ``routes`` model.
    """

    day_type: str
    band: str
    vehicles_per_hour: float | None = None
    routes: Path | None = None


@dataclass(frozen=True)
class SumoConfig:
    """``[sumo]``: the network files (absolute paths), the train's SUMO type, the demand."""

    route_toml: Path
    name: str
    nodes: Path | None
    edges: Path | None
    additional: Path
    connections: Path | None
    tll: Path | None
    route_edges: tuple[str, ...]
    step_length_s: float
    sample_trips: int
    warmup_s: float
    depart_window_s: float
    max_trip_s: float
    cross_street_share: float
    train: TrainVehicleType
    demand: tuple[DemandBand, ...]
    net: Path | None = None
    background: str = "arterial"
    fringe_factor: float = 5.0
    max_signal_wait_s: float = 180.0
    train_entry: str = "moving"
    section_m: float = 0.0
    section_overlap_m: float = 1000.0

    @property
    def route_dir(self) -> Path:
        return self.route_toml.parent

    def demand_of(self, day_type: str, band: str) -> DemandBand:
        """The ``[[sumo.demand]]`` entry of a day type and band."""
        for d in self.demand:
            if d.day_type == day_type and d.band == band:
                return d
        have = ", ".join(f"{d.day_type}/{d.band}" for d in self.demand) or "none"
        raise ConfigError(
            f"{self.route_toml}: no [[sumo.demand]] entry for day_type={day_type!r}, "
            f"band={band!r} (entries: {have})")

    def vehicles_per_hour(self, day_type: str, band: str) -> float:
        """Background demand [veh/h] of a day type and band (0 for the routes model)."""
        return self.demand_of(day_type, band).vehicles_per_hour or 0.0

    def files(self) -> list[Path]:
        """The network and demand input files, in a fixed order."""
        files = [p for p in (self.net, self.nodes, self.edges, self.additional,
                             self.connections, self.tll) if p is not None]
        return files + [d.routes for d in self.demand if d.routes is not None]


@dataclass(frozen=True)
class TimetableConfig:
    """``[timetable]``: the feed, the line and direction, the horizons and service patterns."""

    gtfs: Path
    route_id: str
    direction_id: int
    start_date: dt.date
    horizons_years: tuple[int, ...]
    annual_growth: float
    day_types: tuple[DayType, ...]
    time_bands: tuple[TimeBand, ...]


@dataclass(frozen=True)
class VehicleConfig:
    """``[vehicle]``: one vehicle definition for the multibody, SUMO's mass and the pavement.

    A preset, explicit overrides of its scalar parameters, and the tyres: every wheel position
    carries ``tyre_layout`` tyres at ``tyre_pressure_pa`` (the contact pressure of the pavement
    loads; contact radius from load and pressure, :func:`models.structures.contact_radius_m`).
    The ART's tyre pressure is not published: 850 kPa is assumed (a bus or truck radial tyre).
    """

    preset: str = "paper"
    overrides: tuple[tuple[str, float], ...] = ()
    tyre_pressure_pa: float = 850e3
    tyre_layout: str = "single"
    dual_spacing_m: float | None = None

    def total_mass_kg(self) -> float:
        """Mass of the whole train [kg] (sprung and unsprung)."""
        return self.train_params().total_mass

    def axle_loads_n(self) -> tuple[tuple[str, float], ...]:
        """Static load of every axle [N] on a flat road: ((``car1.axle1``, N), ...)."""
        from models import train

        params = self.train_params()
        st = train.statics(params)
        names = params.wheel_names
        loads: dict[str, float] = {}
        for name, w in zip(names, st.wheel_load):
            axle = name.rsplit(".", 1)[0]
            loads[axle] = loads.get(axle, 0.0) + float(w)
        return tuple(loads.items())

    def train_params(self):
        """The :class:`models.train.TrainParams` this section describes."""
        from models import train

        if self.preset != "paper":  # pragma: no cover - load_route refuses other presets
            raise ConfigError(f"vehicle.preset: allowed values {', '.join(VEHICLE_PRESETS)}; "
                              f"got {self.preset!r}")
        params = train.TrainParams.from_paper()
        if self.overrides:
            params = dataclasses.replace(params, **dict(self.overrides))
        return params

    def load_blocks(self, repetitions: float) -> tuple:
        """The static pavement loads of the vehicle: one
        :class:`models.distress.LoadBlock` per axle (two wheel positions of this vehicle's
        tyres), each with ``repetitions`` axle passes [-]."""
        from models.distress import LoadBlock

        return tuple(LoadBlock(wheel_load_n=load / 2.0, pressure_pa=self.tyre_pressure_pa,
                               repetitions=float(repetitions), layout=self.tyre_layout,
                               dual_spacing_m=self.dual_spacing_m, wheels_per_axle=2)
                     for _, load in self.axle_loads_n())

    def describe(self) -> str:
        """For provenance: the preset and its overrides."""
        extra = ", ".join(f"{k}={v:g}" for k, v in self.overrides)
        tyres = f"{self.tyre_layout} tyres at {self.tyre_pressure_pa / 1e3:g} kPa"
        return f"preset {self.preset}" + (f" with {extra}" if extra else "") + f", {tyres}"


@dataclass(frozen=True)
class RoadConfig:
    """``[road]``: the generated profile's seed and spacing, or a measured profile."""

    seed: int = 0
    dx_m: float = 0.05
    profile_csv: Path | None = None


@dataclass(frozen=True)
class DamageConfig:
    """``[damage]``: the distress models, the headline one, intervention levels, resolution and
    lateral wander (0 for a guided vehicle; the comparison uses human-driven wander)."""

    models: tuple[str, ...] = DAMAGE_MODELS
    headline: str = "mepdg"
    rut_levels_mm: tuple[float, ...] = (10.0, 20.0)
    cracking_level_pct: float = 15.0
    resolution_m: float = 1.0
    wander_sd_m: float = 0.0
    compare_wander_sd_m: float = 0.25

    @property
    def layered(self) -> bool:
        """Whether a model that needs the segments' layered structures runs."""
        return any(m in ("mepdg", "paper-layered") for m in self.models)


@dataclass(frozen=True)
class ControlConfig:
    """``[control]``: the damper as built (lag, dwell) and the controller's sample rate."""

    damper_time_constant_s: float = 0.010
    min_dwell_s: float = 0.010
    sample_rate_hz: float = 1000.0
    laws: tuple = ()
    """``[[control.laws]]``: (strategy, {parameter: value}) pairs, one per tuned law."""

    def law_params(self, strategy: str):
        """The :class:`models.control.LawParams` of ``strategy`` (None: not tuned here)."""
        from models.control import LawParams

        for name, values in self.laws:
            if name == strategy:
                return LawParams(**dict(values))
        return None

    def options(self):
        """The :class:`models.control.ControllerOptions` of the route's vehicle runs."""
        from models.control import ControllerOptions

        return ControllerOptions(sample_rate_hz=self.sample_rate_hz,
                                 damper_time_constant_s=self.damper_time_constant_s,
                                 min_dwell_s=self.min_dwell_s)


@dataclass(frozen=True)
class ScheduleConfig:
    """``[schedule]``: the nightly run's cron expression and time zone."""

    cron: str = "30 1 * * *"
    timezone: str = "UTC"


@dataclass(frozen=True)
class Segment:
    """A pavement segment [chainage_start_m, chainage_end_m) with its structure."""

    id: str
    chainage_start_m: float
    chainage_end_m: float
    slab_thickness_m: float
    stiffness_radius_m: float
    b: float
    cbr_class: str | None
    road_class: str
    structure: str = ""
    pavement: str | None = None

    @property
    def length_m(self) -> float:
        return self.chainage_end_m - self.chainage_start_m


@dataclass(frozen=True)
class RouteConfig:
    """A validated ``route.toml``: one typed part per stage. Paths are absolute."""

    path: Path
    name: str
    title: str
    description: str
    timetable: TimetableConfig
    sumo: SumoConfig
    vehicle: VehicleConfig
    road: RoadConfig
    segments: tuple[Segment, ...]
    schedule: ScheduleConfig
    structures: tuple = ()
    """The ``[[structures]]``: :class:`models.structures.PavementStructure`."""
    damage: DamageConfig = DamageConfig()
    control: ControlConfig = ControlConfig()

    @property
    def route_dir(self) -> Path:
        return self.path.parent

    def structure_of(self, segment: Segment):
        """The layered :class:`~models.structures.PavementStructure` of a segment, or None."""
        if segment.pavement is None:
            return None
        return next(s for s in self.structures if s.name == segment.pavement)

    @property
    def length_m(self) -> float:
        """End chainage of the last segment [m]."""
        return self.segments[-1].chainage_end_m

    def input_files(self) -> list[Path]:
        """Every file the assessment reads, for cache keys and provenance."""
        files = [self.path]
        gtfs = self.timetable.gtfs
        files += sorted(p for p in gtfs.iterdir() if p.is_file()) if gtfs.is_dir() else [gtfs]
        files += self.sumo.files()
        if self.road.profile_csv is not None:
            files.append(self.road.profile_csv)
        return files

    def input_hashes(self) -> dict[str, str]:
        """Path relative to the route folder -> sha256 of every input file."""
        out = {}
        for p in self.input_files():
            try:
                rel = str(p.relative_to(self.route_dir))
            except ValueError:  # a file outside the route folder
                rel = str(p)
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
        return out


# ---------------------------------------------------------------------------------------------
# Reading

def _kind_text(key: Key) -> str:
    return {"str": "a string", "name": "a name (letters, digits, '-', '_')", "int": "an integer",
            "float": "a number", "bool": "true or false", "date": "a date YYYY-MM-DD",
            "time": "a time HH:MM:SS", "file": "a file path relative to route.toml",
            "str-list": "a list of strings", "int-list": "a list of integers",
            "float-list": "a list of numbers",
            "cron": "a 5-field cron expression"}[key.kind]


def _bounds_text(key: Key) -> str:
    parts = []
    if key.low is not None:
        parts.append(f"{'>' if key.low_open else '>='} {key.low:g}")
    if key.high is not None:
        parts.append(f"{'<' if key.high_open else '<='} {key.high:g}")
    return " and ".join(parts)


class _Reader:
    def __init__(self, path: Path):
        self.path = path
        self.base = path.parent

    def fail(self, where: str, msg: str):
        raise ConfigError(f"{self.path}: field '{where}': {msg}")

    def unknown(self, table: Table, where: str, name: str, value: Any) -> None:
        names = [it.name for it in table.items]
        close = difflib.get_close_matches(name, names, n=1, cutoff=0.6)
        hint = f"did you mean {close[0]}? " if close else ""
        what = "table" if isinstance(value, dict) or (
            isinstance(value, list) and value and isinstance(value[0], dict)) else "key"
        full = f"{where}.{name}" if where else name
        label = f"[{full}]" if what == "table" else f"'{full}'"
        allowed = ", ".join(names)
        raise ConfigError(f"{self.path}: unknown {what} {label}: {hint}(allowed in "
                          f"{'[' + where + ']' if where else 'the file'}: {allowed})")

    def table(self, spec: Table, raw: Any, where: str) -> dict[str, Any]:
        """Check one table against its spec; returns {key: checked value or nested dict/list}."""
        if not isinstance(raw, dict):
            self.fail(where, f"must be a table, got {raw!r}")
        for name, value in raw.items():
            if spec.item(name) is None:
                self.unknown(spec, where, name, value)
        out: dict[str, Any] = {}
        for it in spec.items:
            full = f"{where}.{it.name}" if where else it.name
            if isinstance(it, Table):
                if it.name not in raw:
                    if it.required:
                        self.fail(full, f"is missing (a table [{'[' if it.array else ''}{full}"
                                        f"]{']' if it.array else ''} is required)")
                    out[it.name] = [] if it.array else self.table(it, {}, full)
                    continue
                value = raw[it.name]
                if it.array:
                    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
                        self.fail(full, f"must be an array of tables [[{full}]], got {value!r}")
                    if len(value) < it.min_items:
                        self.fail(full, f"at least {it.min_items} [[{full}]] entry is required")
                    out[it.name] = [self.table(it, v, f"{full}[{i}]") for i, v in enumerate(value)]
                else:
                    out[it.name] = self.table(it, value, full)
            else:
                if it.name not in raw:
                    if it.required:
                        self.fail(full, f"is missing ({_kind_text(it)} required)")
                    out[it.name] = it.default
                    continue
                out[it.name] = self.value(it, raw[it.name], full)
        return out

    def value(self, key: Key, value: Any, where: str) -> Any:
        k = key.kind
        bad = f"must be {_kind_text(key)}, got {value!r}"
        if k in ("str", "name", "cron"):
            if not isinstance(value, str):
                self.fail(where, bad)
            if k == "name" and not NAME_RE.match(value):
                self.fail(where, f"must be 1-64 letters, digits, '-' or '_', got {value!r}")
            if k == "cron" and len(value.split()) != 5:
                self.fail(where, bad)
            if key.choices and value not in key.choices:
                # accept the case-insensitive form of single-letter classes (road_class "b")
                upper = value.upper()
                if upper in key.choices and len(upper) == 1:
                    return upper
                self.fail(where, f"allowed values {', '.join(key.choices)}; got {value!r}")
            return value
        if k == "int":
            if isinstance(value, bool) or not isinstance(value, int):
                self.fail(where, bad)
            self.bounds(key, value, where)
            return value
        if k == "float":
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                self.fail(where, bad)
            self.bounds(key, float(value), where)
            return float(value)
        if k == "bool":
            if not isinstance(value, bool):
                self.fail(where, bad)
            return value
        if k == "date":
            if isinstance(value, dt.date) and not isinstance(value, dt.datetime):
                return value
            if isinstance(value, str):
                try:
                    return dt.date.fromisoformat(value)
                except ValueError:
                    pass
            self.fail(where, bad)
        if k == "time":
            if not isinstance(value, str):
                self.fail(where, bad)
            try:
                return parse_time(value)
            except ValueError:
                self.fail(where, bad)
        if k == "file":
            if not isinstance(value, str) or not value:
                self.fail(where, bad)
            p = (self.base / value).resolve()
            if not p.exists():
                self.fail(where, f"file {p} does not exist")
            return p
        if k in ("str-list", "int-list", "float-list"):
            item_type = {"str-list": str, "int-list": int, "float-list": int | float}[k]
            if (not isinstance(value, list) or not value
                    or any(not isinstance(v, item_type) or isinstance(v, bool) for v in value)):
                self.fail(where, f"must be {_kind_text(key)} (not empty), got {value!r}")
            if key.choices:
                wrong = [v for v in value if v not in key.choices]
                if wrong:
                    self.fail(where, f"allowed values {', '.join(key.choices)}; got {value!r}")
            if k in ("int-list", "float-list"):
                for v in value:
                    self.bounds(key, v, where)
            return [float(v) for v in value] if k == "float-list" else list(value)
        raise AssertionError(k)  # pragma: no cover - every kind is handled above

    def bounds(self, key: Key, v: float, where: str) -> None:
        lo, hi = key.low, key.high
        if (lo is not None and (v <= lo if key.low_open else v < lo)) or (
                hi is not None and (v >= hi if key.high_open else v > hi)):
            unit = f" {key.unit}" if key.unit else ""
            self.fail(where, f"must be {_bounds_text(key)}{unit}, got {v!r}")


def load_route(route_dir_or_file) -> RouteConfig:
    """Read and validate ``route.toml`` (a folder holding one, or the file itself).

    Raises
    ------
    ConfigError
        Naming the file and key path, the allowed values and the value found; unknown keys
        and tables name the nearest valid one.
    """
    p = Path(route_dir_or_file)
    path = (p / "route.toml") if p.is_dir() else p
    path = path.resolve()
    if not path.is_file():
        raise ConfigError(f"{path}: route configuration not found (expected a route.toml)")
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text: {exc}") from None
    r = _Reader(path)
    doc = r.table(SCHEMA, raw, "")
    route = doc["route"]
    timetable = _timetable(r, doc["timetable"])
    vehicle = _vehicle(r, doc["vehicle"])
    sumo = _sumo(r, doc["sumo"], route["name"], timetable, vehicle)
    structures = _structures(r, doc["structures"])
    segments = _segments(r, doc["segments"])
    names = [st.name for st in structures]
    damage = _damage(r, doc["damage"])
    for i, seg in enumerate(segments):
        if seg.pavement is not None and seg.pavement not in names:
            r.fail(f"segments[{i}].pavement", f"allowed values (the [[structures]] names) "
                                              f"{', '.join(names) or 'none defined'}; got {seg.pavement!r}")
        if seg.pavement is None and damage.layered:
            need = ", ".join(m for m in damage.models if m != "paper")
            r.fail(f"segments[{i}].pavement", f"is required by damage.models {need} (a "
                                              f"[[structures]] name), or set damage.models = "
                                              f"[\"paper\"]")
    return RouteConfig(
        path=path, name=route["name"], title=route["title"] or route["name"],
        description=route["description"], timetable=timetable, sumo=sumo, vehicle=vehicle,
        road=RoadConfig(seed=doc["road"]["seed"], dx_m=doc["road"]["dx_m"],
                        profile_csv=doc["road"]["profile_csv"]),
        segments=segments,
        schedule=ScheduleConfig(cron=doc["schedule"]["cron"],
                                timezone=doc["schedule"]["timezone"]),
        structures=structures, damage=damage,
        control=_control(r, doc["control"], vehicle))


def _control(r: _Reader, c: dict, vehicle: VehicleConfig) -> ControlConfig:
    from models.control import LawParams, law

    params = vehicle.train_params()
    laws = []
    seen = set()
    for i, row in enumerate(c["laws"]):
        w = f"control.laws[{i}]"
        name = row["strategy"]
        if name in seen:
            r.fail(f"{w}.strategy", f"strategy {name!r} has parameters twice")
        seen.add(name)
        allowed = law(name).parameters
        values = {k: v for k, v in row.items() if k != "strategy" and v is not None}
        for k in values:
            if k not in allowed:
                r.fail(f"{w}.{k}", f"{name} does not read {k}; its parameters: "
                                   f"{', '.join(allowed)}")
        for k in ("c_min", "c_max"):
            if k in values and not (params.c_min - 1e-9 <= values[k] <= params.c_max + 1e-9):
                r.fail(f"{w}.{k}", f"must lie inside the damper's physical range, the vehicle's "
                                   f"c_min..c_max = {params.c_min:g}..{params.c_max:g} N s/m; "
                                   f"got {values[k]:g}")
        lo = values.get("c_min", params.c_min)
        hi = values.get("c_max", params.c_max)
        if lo > hi:
            r.fail(f"{w}.c_min", f"({lo:g}) exceeds c_max ({hi:g})")
        try:
            LawParams(**values)
        except ValueError as exc:
            r.fail(w, str(exc))
        laws.append((name, tuple(values.items())))
    return ControlConfig(damper_time_constant_s=c["damper_time_constant_s"],
                         min_dwell_s=c["min_dwell_s"], sample_rate_hz=c["sample_rate_hz"],
                         laws=tuple(laws))


def _unique(r: _Reader, names: list[str], where: str, what: str) -> None:
    seen = set()
    for i, n in enumerate(names):
        if n in seen:
            r.fail(f"{where}[{i}].name", f"{what} {n!r} is defined twice")
        seen.add(n)


def _timetable(r: _Reader, tt: dict) -> TimetableConfig:
    day_types = tuple(DayType(d["name"], tuple(d["weekdays"])) for d in tt["day_types"])
    _unique(r, [d.name for d in day_types], "timetable.day_types", "day type")
    owner: dict[str, str] = {}
    for i, d in enumerate(day_types):
        for w in d.weekdays:
            if w in owner:
                r.fail(f"timetable.day_types[{i}].weekdays",
                       f"{w!r} is already in day type {owner[w]!r}; a date belongs to one day type")
            owner[w] = d.name
    bands = tuple(TimeBand(b["name"], b["start"], b["end"]) for b in tt["time_bands"])
    _unique(r, [b.name for b in bands], "timetable.time_bands", "band")
    for i, b in enumerate(bands):
        if b.end_s <= b.start_s:
            r.fail(f"timetable.time_bands[{i}].end", f"must be after start ({b.start}), got {b.end!r}")
        if i and b.start_s < bands[i - 1].end_s:
            r.fail(f"timetable.time_bands[{i}].start",
                   f"bands must be in order and not overlap: {b.start} is before the end of "
                   f"{bands[i - 1].name!r} ({bands[i - 1].end})")
    return TimetableConfig(
        gtfs=tt["gtfs"], route_id=tt["route_id"], direction_id=tt["direction_id"],
        start_date=tt["start_date"], horizons_years=tuple(tt["horizons_years"]),
        annual_growth=tt["annual_growth"], day_types=day_types, time_bands=bands)


def _sumo(r: _Reader, s: dict, name: str, tt: TimetableConfig,
          vehicle: VehicleConfig) -> SumoConfig:
    # one vehicle definition: SUMO's mass is the [vehicle]'s (SUMO's Krauss model does not use
    # it; it is recorded with the trajectories and used by SUMO's energy models)
    mass = vehicle.total_mass_kg()
    given = s["train"]["mass_kg"]
    if given is not None and abs(given - mass) > 0.005 * mass:
        r.fail("sumo.train.mass_kg", f"is {given:g} kg but the [vehicle] ({vehicle.describe()}) "
                                     f"weighs {mass:.0f} kg; leave mass_kg out (it follows the "
                                     f"vehicle) or change the vehicle")
    try:
        train = TrainVehicleType(**{**s["train"], "mass_kg": mass})
    except ConfigError as exc:
        raise ConfigError(f"{r.path}: field 'sumo.{exc}'") from None
    if s["net"] is not None:
        for k in ("nodes", "edges", "connections", "tll"):
            if s[k] is not None:
                r.fail(f"sumo.{k}", "is a netconvert input; with sumo.net (a built network) "
                                    "leave nodes, edges, connections and tll out")
    elif s["nodes"] is None or s["edges"] is None:
        r.fail("sumo.net", "is missing: give a built network (net = \"city.net.xml\") or the "
                           "plain-XML nodes and edges files")
    background = s["background"] or ("random" if s["net"] is not None else "arterial")
    if s["section_m"] > 0 and background != "arterial":
        r.fail("sumo.section_m", f"sections need sumo.background = \"arterial\" (each section "
                                 f"draws the corridor model's traffic of its own stretch); here "
                                 f"{background!r}: set section_m = 0 or use the arterial model")
    dnames = [d.name for d in tt.day_types]
    bnames = [b.name for b in tt.time_bands]
    demand = []
    seen = set()
    for i, d in enumerate(s["demand"]):
        w = f"sumo.demand[{i}]"
        if d["day_type"] not in dnames:
            r.fail(f"{w}.day_type", f"allowed values {', '.join(dnames)}; got {d['day_type']!r}")
        if d["band"] not in bnames:
            r.fail(f"{w}.band", f"allowed values {', '.join(bnames)}; got {d['band']!r}")
        if (d["day_type"], d["band"]) in seen:
            r.fail(w, f"a second entry for day_type {d['day_type']!r}, band {d['band']!r}")
        seen.add((d["day_type"], d["band"]))
        if background == "routes":
            if d["routes"] is None:
                r.fail(f"{w}.routes", "is missing: sumo.background = \"routes\" reads each "
                                      "band's background from its own .rou.xml")
            if d["vehicles_per_hour"] is not None:
                r.fail(f"{w}.vehicles_per_hour", "is not used by sumo.background = "
                                                 "\"routes\" (the routes file is the demand)")
        else:
            if d["vehicles_per_hour"] is None:
                r.fail(f"{w}.vehicles_per_hour", f"is missing (a number >= 0 veh/h required "
                                                 f"by sumo.background = \"{background}\")")
            if d["routes"] is not None:
                r.fail(f"{w}.routes", f"is only read with sumo.background = \"routes\" "
                                      f"(here {background!r})")
        demand.append(DemandBand(d["day_type"], d["band"], d["vehicles_per_hour"], d["routes"]))
    return SumoConfig(
        route_toml=r.path, name=name, nodes=s["nodes"], edges=s["edges"],
        additional=s["additional"], connections=s["connections"], tll=s["tll"],
        route_edges=tuple(s["route_edges"]), step_length_s=s["step_length_s"],
        sample_trips=s["sample_trips"], warmup_s=s["warmup_s"],
        depart_window_s=s["depart_window_s"], max_trip_s=s["max_trip_s"],
        cross_street_share=s["cross_street_share"], train=train, demand=tuple(demand),
        net=s["net"], background=background, fringe_factor=s["fringe_factor"],
        max_signal_wait_s=s["max_signal_wait_s"], train_entry=s["train_entry"],
        section_m=s["section_m"], section_overlap_m=s["section_overlap_m"])


def _vehicle(r: _Reader, v: dict) -> VehicleConfig:
    overrides = tuple((k.name, v[k.name]) for k in VEHICLE_OVERRIDES if v[k.name] is not None)
    if v["tyre_layout"] == "dual" and v["dual_spacing_m"] is None:
        r.fail("vehicle.dual_spacing_m", "is required with tyre_layout = \"dual\"")
    if v["tyre_layout"] == "single" and v["dual_spacing_m"] is not None:
        r.fail("vehicle.dual_spacing_m", "is only used with tyre_layout = \"dual\"")
    cfg = VehicleConfig(preset=v["preset"], overrides=overrides,
                        tyre_pressure_pa=v["tyre_pressure_pa"], tyre_layout=v["tyre_layout"],
                        dual_spacing_m=v["dual_spacing_m"])
    if not overrides:
        return cfg  # a preset is valid by construction (and building it imports numba)
    try:
        cfg.train_params()
    except ValueError as exc:  # the parameters' own consistency checks (c_min <= c_max ...)
        r.fail("vehicle", str(exc))
    return cfg


def _damage(r: _Reader, d: dict) -> DamageConfig:
    models = tuple(dict.fromkeys(d["models"]))
    if d["headline"] not in models:
        r.fail("damage.headline", f"must be one of damage.models ({', '.join(models)}); got "
                                  f"{d['headline']!r}")
    return DamageConfig(models=models, headline=d["headline"],
                        rut_levels_mm=tuple(sorted(d["rut_levels_mm"])),
                        cracking_level_pct=d["cracking_level_pct"],
                        resolution_m=d["resolution_m"], wander_sd_m=d["wander_sd_m"],
                        compare_wander_sd_m=d["compare_wander_sd_m"])


def _structures(r: _Reader, rows: list[dict]) -> tuple:
    from models.structures import Layer, PavementStructure

    out = []
    for i, st in enumerate(rows):
        w = f"structures[{i}]"
        layers = []
        for j, ly in enumerate(st["layers"]):
            lw = f"{w}.layers[{j}]"
            last = j == len(st["layers"]) - 1
            if last and ly["thickness_m"] is not None:
                r.fail(f"{lw}.thickness_m", "the last layer is the subgrade half-space: leave "
                                            f"thickness_m out, got {ly['thickness_m']!r}")
            if not last and ly["thickness_m"] is None:
                r.fail(f"{lw}.thickness_m", "is missing (every layer but the last needs one)")
            if ly["temperature_c"] is not None and ly["temperature_monthly_c"] is not None:
                r.fail(f"{lw}.temperature_monthly_c", "give temperature_c or "
                                                      "temperature_monthly_c, not both")
            temp = ly["temperature_c"]
            if ly["temperature_monthly_c"] is not None:
                temp = tuple(ly["temperature_monthly_c"])
                if len(temp) != 12:
                    r.fail(f"{lw}.temperature_monthly_c", f"needs 12 values, got {len(temp)}")
            try:
                layers.append(Layer(ly["material"], ly["thickness_m"], ly["modulus_pa"],
                                    ly["poisson"], ly["moisture_content_pct"],
                                    ly["modulus_of_rupture_pa"], temp))
            except InputError as exc:
                r.fail(lw, str(exc))
        try:
            out.append(PavementStructure(st["name"], tuple(layers)))
        except InputError as exc:
            r.fail(w, str(exc))
    _unique(r, [s.name for s in out], "structures", "structure")
    return tuple(out)


def _segments(r: _Reader, rows: list[dict]) -> tuple[Segment, ...]:
    segs = []
    for i, s in enumerate(rows):
        w = f"segments[{i}]"
        if s["chainage_end_m"] <= s["chainage_start_m"]:
            r.fail(f"{w}.chainage_end_m",
                   f"must exceed chainage_start_m ({s['chainage_start_m']}), got {s['chainage_end_m']!r}")
        b, cbr = s["b"], s["cbr_class"]
        if cbr is None and b is None:
            r.fail(f"{w}.cbr_class", f"give cbr_class (one of {', '.join(CBR_B)}) or b")
        if b is None:
            b = CBR_B[cbr]
        segs.append(Segment(s["id"], s["chainage_start_m"], s["chainage_end_m"],
                            s["slab_thickness_m"], s["stiffness_radius_m"], float(b), cbr,
                            s["road_class"], s["structure"], s["pavement"]))
    if segs[0].chainage_start_m != 0:
        r.fail("segments[0].chainage_start_m", f"must be 0, got {segs[0].chainage_start_m!r}")
    for i, (a, b) in enumerate(zip(segs, segs[1:])):
        if b.chainage_start_m != a.chainage_end_m:
            r.fail(f"segments[{i + 1}].chainage_start_m",
                   f"must equal the previous segment's end {a.chainage_end_m}, got {b.chainage_start_m!r}")
    _unique_ids = [s.id for s in segs]
    for i, sid in enumerate(_unique_ids):
        if sid in _unique_ids[:i]:
            r.fail(f"segments[{i}].id", f"segment id {sid!r} is used twice")
    return tuple(segs)


# ---------------------------------------------------------------------------------------------
# The reference

def _default_text(key: Key) -> str:
    if key.required:
        return "required"
    if key.default is None:
        return "-"
    if isinstance(key.default, float):
        return f"{key.default:.6g}"
    if isinstance(key.default, str):
        return f'"{key.default}"'
    return str(key.default).replace("'", '"')


def _walk(table: Table, prefix: str):
    yield prefix, table
    for it in table.items:
        if isinstance(it, Table):
            yield from _walk(it, f"{prefix}.{it.name}" if prefix else it.name)


def reference_markdown() -> str:
    """``docs/route_toml.md``: every table and key of :data:`SCHEMA`."""
    lines = ["# route.toml reference", "",
             "Generated from `pipeline.config.SCHEMA` by `pipeline.config.reference_markdown()`; "
             "a test fails when this file is stale. Regenerate with",
             "`python -c \"from pipeline.config import reference_markdown as r; "
             "open('docs/route_toml.md', 'w').write(r())\"`.", "",
             "Unknown tables and keys are errors naming the nearest valid key.", "",
             "**Chainage** is defined once: metres along the lanes the train drives (on each "
             "route edge the rightmost lane a bus may use, plus the junction lanes between "
             "edges) from the start of the first route edge. Segments, bus stops, trajectories "
             "and every dataset use it; `trackwear route-info ROUTE_DIR` prints the edges, stops, "
             "signals and segments on it, and the segments must cover exactly [0, route "
             "length] (within 1 m).", "",
             "**Day types and holidays**: a service date belongs to the day type of its weekday. "
             "Holidays are whatever the feed's calendar_dates.txt makes them: the trips that run "
             "on a holiday (e.g. a Sunday service added and the weekday service removed) are "
             "counted under the day type of the holiday's weekday, in the bands of their first "
             "departures. Every trip must start inside a band, and every weekday with trips must "
             "be in a day type (`validate` names the trips or dates that are not).", ""]
    for prefix, table in _walk(SCHEMA, ""):
        if not prefix:
            continue
        keys = [k for k in table.items if isinstance(k, Key)]
        head = f"[[{prefix}]]" if table.array else f"[{prefix}]"
        need = "required" if table.required else "optional"
        lines += [f"## `{head}` ({need})", "", table.doc[0].upper() + table.doc[1:] + ".", ""]
        if not keys:
            continue
        lines += ["| key | type | unit | default | allowed | description |",
                  "|---|---|---|---|---|---|"]
        for k in keys:
            allowed = ", ".join(k.choices) if k.choices else _bounds_text(k)
            lines.append(f"| `{k.name}` | {k.kind} | {k.unit} | {_default_text(k)} | "
                         f"{allowed} | {k.doc} |")
        lines.append("")
    return "\n".join(lines)


def schema_keys() -> Mapping[str, Key]:
    """Every key by its dotted path (``sumo.train.mass_kg``), for tools and tests."""
    out = {}
    for prefix, table in _walk(SCHEMA, ""):
        for k in table.items:
            if isinstance(k, Key):
                out[f"{prefix}.{k.name}" if prefix else k.name] = k
    return out
