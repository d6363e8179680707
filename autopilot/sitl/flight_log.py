"""The flight log: one row per control sample, NED like the tlog, units in every column name.

Columns (:func:`columns`): time; mode, armed, controller, mission item; the
true and the estimated state; the setpoint; the latest sensor readings (IMU,
ultrasonic, position sensor: held until the next sample); rotor commands;
battery; timing (controller, estimator, whole loop) and the SDRE's fallback.
``quad-autopilot --log-dir`` (:meth:`FlightLog.write`) and ``quad-sim fly
--log`` (:meth:`FlightLog.write_row`) write these same columns; what a flight
does not have is NaN.  Frames: positions are local NED metres from the same origin
as LOCAL_POSITION_NED (the CG resting at the start), velocities NED, Euler
angles ZYX NED/FRD, body vectors (rates, IMU) FRD.  The paper's z-up frames
are converted in :mod:`sim.frames` only.

Formats: Parquet (default; ``pandas.read_parquet(path)``,
``polars.read_parquet(path)``) or CSV.  Rows are buffered and written every
``flush_interval_s`` of wall time by a background thread, so the control
loop never waits for the disk (unless the writer falls a whole interval
behind).  Either format is readable after ``kill -9`` and misses at most the
rows of the last interval and the chunk being written: CSV is appended and
fsynced; Parquet
goes to finished part files (``NAME.parquet.parts/part-NNNNNN.parquet``,
each written under a dot-name and renamed, a directory pandas, Polars and
pyarrow read in one call) that :meth:`FlightLog.close` merges into
``NAME.parquet``.
"""

from __future__ import annotations

import os
import shutil
from concurrent.futures import Future, ThreadPoolExecutor, wait
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq

from autopilot.control.interface import FLIGHT_CONTROLLERS, SETPOINT_MODES
from autopilot.flight.mode_types import Mode
from autopilot.sitl import ulog
from sim import frames

FORMATS = ("parquet", "csv", "ulog")
SUFFIXES = {"parquet": ".parquet", "csv": ".csv", "ulog": ".ulg"}  # (ULog: PX4's file suffix)


def format_of(path) -> str:
    """The log format a file name asks for by its suffix (``.parquet``, ``.csv`` or ``.ulg``)."""
    suffix = Path(path).suffix.lower()
    for fmt, s in SUFFIXES.items():
        if suffix == s:
            return fmt
    raise ValueError(f"log file: must end in .parquet, .csv or .ulg, got {str(path)!r}")


#: what a ULog reader is told of the columns (ULog has no units of its own)
ULOG_INFO = {"sys_name": "quadpilot",
             "frames": "positions NED from the LOCAL_POSITION_NED origin, Euler angles NED/FRD, body rates and IMU FRD",
             "units": "SI, named in each field (m, m_s, rad, rad_s, m_s2, t, v, a, us)"}
#: the text columns' values, in the order a ULog log numbers them
ULOG_ENUMS = {"mode": (*(m.value for m in Mode), "headless"), "sp_mode": ("idle", *SETPOINT_MODES),
              "controller": FLIGHT_CONTROLLERS,
              "fallback": ("", "last_good", "lqr")}
_NED = ("north", "east", "down")
_FRD = ("x_frd", "y_frd", "z_frd")


def _state(prefix: str) -> list[str]:
    return ([f"{prefix}_{a}_m" for a in _NED] + [f"{prefix}_v_{a}_m_s" for a in _NED]
            + [f"{prefix}_{a}_rad" for a in ("roll", "pitch", "yaw")]
            + [f"{prefix}_{a}_frd_rad_s" for a in ("p", "q", "r")])  # fmt: skip


#: The float columns, in the order of the raw buffer (after ``time_s``).
FLOAT_COLUMNS = (
    _state("true") + _state("est")
    + [f"sp_{a}_m" for a in _NED] + ["sp_yaw_rad", "sp_roll_rad", "sp_pitch_rad", "sp_thrust_n"]
    + [f"imu_accel_{a}_m_s2" for a in _FRD] + [f"imu_gyro_{a}_rad_s" for a in _FRD]
    + [f"imu_mag_{a}_t" for a in _FRD] + ["sonar_range_m"] + [f"possensor_{a}_m" for a in _NED]
    + [f"rotor{i}_cmd_rad_s" for i in range(1, 5)]
    + ["battery_v", "battery_a", "controller_us", "estimator_us", "loop_us"]
)  # fmt: skip
_INT_COLUMNS = ("armed", "mission_seq", "deadline_misses")
_STR_COLUMNS = ("mode", "sp_mode", "controller", "fallback")
_N_RAW = 1 + len(FLOAT_COLUMNS) + len(_INT_COLUMNS)
_I = {name: 1 + i for i, name in enumerate((*FLOAT_COLUMNS, *_INT_COLUMNS))}  # raw buffer index


def columns() -> list[str]:
    """Every column, in the file's order."""
    return ["time_s", "mode", "armed", "controller", "mission_seq", "sp_mode", *FLOAT_COLUMNS, "deadline_misses",
            "fallback"]


def _span(first: str, n: int) -> slice:
    return slice(_I[first], _I[first] + n)


class FlightLog:
    """The flight log of one ``quad-autopilot`` run.

    Parameters
    ----------
    path : Path
        The log file (``.parquet`` or ``.csv``, by ``fmt``).
    fmt : {"parquet", "csv"}
    flush_interval_s : float
        Wall seconds between writes (the most a ``kill -9`` loses).
    origin_m : (3,) array
        The K0 point the NED positions count from (the vehicle's local origin).
    """

    def __init__(self, path: Path, fmt: str = "parquet", flush_interval_s: float = 1.0, origin_m=(0.0, 0.0, 0.0)):
        if fmt not in FORMATS:
            raise ValueError(f"fmt: must be one of {FORMATS}, got {fmt!r}")
        if not flush_interval_s > 0:
            raise ValueError(f"flush_interval_s: must be > 0, got {flush_interval_s!r}")
        self.path = Path(path)
        self.fmt = fmt
        self.parts_dir = self.path.with_name(self.path.name + ".parts") if fmt == "parquet" else None
        if self.parts_dir is not None:
            self.parts_dir.mkdir(parents=True, exist_ok=False)
        else:
            self.path.write_bytes(b"")  # a failure to create it shows now, not in the writer thread
        self._origin = np.asarray(origin_m, dtype=float)
        self._interval = flush_interval_s
        self._last_flush = None
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="flight-log")
        self._pending: list[Future] = []
        self._parts = 0
        self._header_written = False
        self._new_chunk()
        self.closed = False

    def _new_chunk(self) -> None:
        self._raw = np.full((64, _N_RAW), np.nan)
        self._n = 0
        self._strings: list[tuple[str, str, str, str]] = []

    # ------------------------------------------------------------ the loop's side (cheap)
    def write(self, vehicle) -> None:
        """Buffer one row: the vehicle's last sample (``SimulatedVehicle.record()``)."""
        r = vehicle.record()
        self.write_row(r.time_s, r.true_x, r.est_x, r.setpoint, r.rotor_cmd_rad_s, mode=r.mode, armed=r.armed,
                       controller=r.controller, mission_seq=r.mission_seq, deadline_misses=r.deadline_misses,
                       imu=r.imu, sonar=r.sonar, fix_position_m=r.fix_position_m, battery=r.battery_v_a,
                       controller_s=r.controller_s, estimator_s=r.estimator_s, loop_s=r.loop_s,
                       fallback=r.fallback)  # fmt: skip

    def write_row(self, time_s: float, true_x, est_x, sp, rotor_cmd_rad_s, *, mode: str, armed: bool,
                  controller: str, mission_seq: int = -1, deadline_misses: int = 0, imu=None, sonar=None,
                  fix_position_m=None, battery=(np.nan, np.nan), controller_s: float = np.nan,
                  estimator_s: float = np.nan, loop_s: float = np.nan, fallback: str = "") -> None:
        """Buffer one row: the true and estimated states (12, K0 z-up / FLU) and setpoint, the rest as known.

        What a flight does not have (a headless flight has no sensors logged,
        no battery, no mission) is left NaN, so every flight writes the same
        columns.
        """
        if self._n == len(self._raw):
            self._raw = np.concatenate([self._raw, np.full_like(self._raw, np.nan)])
        row = self._raw[self._n]
        self._n += 1
        row[0] = time_s
        row[_span("true_north_m", 12)] = true_x
        row[_span("est_north_m", 12)] = est_x
        if sp is not None:
            row[_span("sp_north_m", 3)] = sp.position_m
            row[_span("sp_yaw_rad", 3)] = (sp.yaw_rad, sp.roll_rad, sp.pitch_rad)
            row[_I["sp_thrust_n"]] = np.nan if sp.thrust_n is None else sp.thrust_n
        else:
            row[_span("sp_north_m", 7)] = np.nan
        if imu is not None:
            row[_span("imu_accel_x_frd_m_s2", 3)] = imu.accel_m_s2
            row[_span("imu_gyro_x_frd_rad_s", 3)] = imu.gyro_rad_s
            row[_span("imu_mag_x_frd_t", 3)] = imu.mag_t
        row[_I["sonar_range_m"]] = np.nan if sonar is None or sonar.range_m is None else sonar.range_m
        if fix_position_m is not None:
            row[_span("possensor_north_m", 3)] = fix_position_m
        row[_span("rotor1_cmd_rad_s", 4)] = rotor_cmd_rad_s
        row[_span("battery_v", 5)] = (*battery, controller_s * 1e6, estimator_s * 1e6, loop_s * 1e6)
        row[_span("armed", 3)] = (armed, mission_seq, deadline_misses)
        self._strings.append((mode, "idle" if sp is None else sp.mode, controller, fallback))

    def maybe_flush(self, now_s: float) -> None:
        """Hand the rows buffered so far to the writer when ``flush_interval_s`` has passed since the last time."""
        if self._last_flush is None:
            self._last_flush = now_s
        elif now_s - self._last_flush >= self._interval:
            self.flush()
            self._last_flush = now_s

    def flush(self) -> None:
        """Hand the buffered rows to the writer thread (returns at once)."""
        if self._n:
            raw, strings = self._raw[: self._n], self._strings
            self._new_chunk()
            if self._pending:  # the previous chunk must be on disk before a new one queues: at most one in flight
                wait(self._pending[-1:])
            self._pending = [f for f in self._pending if f.exception() is not None]  # failures: raised by close()
            self._pending.append(self._pool.submit(self._write_chunk, raw, strings))

    def close(self) -> None:
        """Write what is buffered, wait for the writer, and (Parquet) merge the parts into one file."""
        if self.closed:
            return
        self.closed = True
        self.flush()
        self._pool.shutdown(wait=True)
        for f in self._pending:
            f.result()  # a write error surfaces here
        if self.parts_dir is not None:
            _merge_parts(self.parts_dir, self.path)

    # ------------------------------------------------------------ the writer thread
    def _table(self, raw: np.ndarray, strings) -> pa.Table:
        """The rows in NED/FRD, typed: float32 for the measurements, float64 for time."""
        ned = np.array(raw[:, 1 : 1 + len(FLOAT_COLUMNS)])
        j = {name: i for i, name in enumerate(FLOAT_COLUMNS)}

        def conv(first: str, fn, origin: bool = False) -> None:
            s = slice(j[first], j[first] + 3)
            ned[:, s] = fn(ned[:, s] - self._origin if origin else ned[:, s])

        for p in ("true", "est"):
            conv(f"{p}_north_m", frames.zup_to_ned, origin=True)
            conv(f"{p}_v_north_m_s", frames.zup_to_ned)
            conv(f"{p}_roll_rad", frames.euler_rows_zup_to_ned)
            conv(f"{p}_p_frd_rad_s", frames.flu_to_frd)
        conv("sp_north_m", frames.zup_to_ned, origin=True)
        sp_euler = ned[:, [j["sp_roll_rad"], j["sp_pitch_rad"], j["sp_yaw_rad"]]]
        ned[:, [j["sp_roll_rad"], j["sp_pitch_rad"], j["sp_yaw_rad"]]] = frames.euler_rows_zup_to_ned(sp_euler)
        for first in ("imu_accel_x_frd_m_s2", "imu_gyro_x_frd_rad_s", "imu_mag_x_frd_t"):
            conv(first, frames.flu_to_frd)
        conv("possensor_north_m", frames.zup_to_ned, origin=True)
        mode, sp_mode, controller, fallback = zip(*strings, strict=True)
        data = {
            "time_s": pa.array(raw[:, 0]),
            "mode": pa.array(mode).dictionary_encode(),
            "armed": pa.array(raw[:, _I["armed"]].astype(bool)),
            "controller": pa.array(controller).dictionary_encode(),
            "mission_seq": pa.array(raw[:, _I["mission_seq"]].astype(np.int32)),
            "sp_mode": pa.array(sp_mode).dictionary_encode(),
        }
        for name, i in j.items():
            data[name] = pa.array(ned[:, i].astype(np.float32))
        data["deadline_misses"] = pa.array(raw[:, _I["deadline_misses"]].astype(np.int64))
        data["fallback"] = pa.array(fallback).dictionary_encode()  # the SDRE's fallback gain this sample, or ""
        return pa.table(data)

    def _write_chunk(self, raw: np.ndarray, strings) -> None:
        table = self._table(raw, strings)
        if self.fmt == "ulog":
            with open(self.path, "ab") as f:
                if not self._header_written:
                    f.write(ulog.header(table.schema, int(round(float(raw[0, 0]) * 1e6)), ULOG_INFO, ULOG_ENUMS))
                f.write(ulog.data_messages(table, ULOG_ENUMS))
                f.flush()
                os.fsync(f.fileno())
            self._header_written = True
            return
        if self.parts_dir is None:
            with open(self.path, "ab") as f:
                options = pa_csv.WriteOptions(include_header=not self._header_written)
                pa_csv.write_csv(table.cast(_plain_schema(table.schema)), f, options)
                f.flush()
                os.fsync(f.fileno())
            self._header_written = True
            return
        name = f"part-{self._parts:06d}.parquet"
        tmp = self.parts_dir / f".{name}.tmp"  # dot-names: readers of the directory skip them
        pq.write_table(table, tmp, **_parquet_options())
        os.replace(tmp, self.parts_dir / name)
        self._parts += 1


def _parquet_options() -> dict:
    """Floats byte-stream-split (sensor noise does not repeat: dictionaries only grow), strings as dictionaries."""
    return dict(compression="zstd", use_byte_stream_split=list(FLOAT_COLUMNS), use_dictionary=list(_STR_COLUMNS))


def _plain_schema(schema: pa.Schema) -> pa.Schema:
    """Dictionary columns as plain strings (CSV has no dictionaries)."""
    return pa.schema([pa.field(f.name, pa.string()) if pa.types.is_dictionary(f.type) else f for f in schema])


def _merge_parts(parts_dir: Path, path: Path, rows_per_group: int = 30_000) -> None:
    """The parts, in order, as one Parquet file ``path``; the parts directory removed after."""
    merge_parts_into(parts_dir, path, rows_per_group)
    shutil.rmtree(parts_dir)


def merge_parts_into(parts_dir: Path, path: Path, rows_per_group: int = 30_000) -> bool:
    """The finished parts of ``parts_dir``, in order, as one Parquet file ``path`` (the parts left as they are).

    Also what the log protocol serves of a Parquet log still being written
    (`autopilot.sitl.flight_log_store`).  False when there are no rows yet (no file).
    """
    parts = sorted(parts_dir.glob("part-*.parquet"))
    tmp = path.with_name(f".{path.name}.tmp")
    writer = None
    batch: list[pa.Table] = []
    rows = 0
    try:
        for part in parts:
            batch.append(pq.read_table(part))
            rows += batch[-1].num_rows
            if rows >= rows_per_group or part == parts[-1]:
                table = pa.concat_tables(batch).unify_dictionaries().combine_chunks()
                if writer is None:
                    writer = pq.ParquetWriter(tmp, table.schema, **_parquet_options())
                writer.write_table(table.cast(writer.schema), row_group_size=rows_per_group)
                batch, rows = [], 0
    finally:
        if writer is not None:
            writer.close()
    if writer is not None:  # (no rows at all: no file)
        os.replace(tmp, path)
    return writer is not None
