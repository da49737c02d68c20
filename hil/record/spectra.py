"""The spectra of a run on a random road: Welch PSDs of body acceleration, dynamic tyre load
and suspension working space, for the run and its passive baseline, and their RMS in the
body-resonance and wheel-hop bands of the quarter car.

:func:`run_spectra` computes them, :func:`spectra_summary` is the ``psd`` part of
``summary.json`` and writes ``psd.csv`` (one row per frequency line up to 100 Hz).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from hil.baselines import LABELS, PASSIVE_DAMPER
from hil.record.comfort import ComfortError

#: The signals whose PSDs a random-road run reports, with units.
SPECTRUM_SIGNALS: dict[str, str] = {"body_acc": "m/s2", "tire_load": "N", "susp_defl": "m"}
PSD_NAME = "psd.csv"
SEGMENT_S = 8.0  # Welch segment [s]: 0.125 Hz lines, 14 averages on a 60 s road
#: Fewer Welch segments than this and the summary, the printed table and the figure warn:
#: each line of a PSD averaged over K segments scatters by about 1/sqrt(K) (35 % at 8).
MIN_SEGMENTS = 8
_CSV_MAX_HZ = 100.0
#: The vehicle of the paper's Table 2, for bands when the plant does not give its own.
_TABLE2 = {"ms": 317.5, "mu": 45.4, "ks": 20000.0, "ku": 192000.0}


def welch_segments(n_samples: int, fs: float, segment_s: float = SEGMENT_S) -> tuple[int, int]:
    """(samples a segment, segments averaged) of :func:`welch_psd` on ``n_samples`` samples
    at ``fs`` [Hz]: segments of ``segment_s`` [s] (shorter records: one, the whole record),
    each starting half a segment after the one before."""
    n = int(min(n_samples, round(segment_s * fs)))
    return n, (1 + (n_samples - n) // (n - n // 2) if n > 1 else 0)


def welch_psd(x: np.ndarray, fs: float, segment_s: float = SEGMENT_S
              ) -> tuple[np.ndarray, np.ndarray]:
    """One-sided Welch PSD of ``x`` (unit u): frequencies [Hz] and PSD [u^2/Hz], Hann
    segments of ``segment_s`` [s] (shorter records: the whole record), half overlap, mean
    removed (:func:`welch_segments` says how many segments it averages)."""
    a = np.asarray(x, dtype=float)
    n, _ = welch_segments(a.size, fs, segment_s)
    if n < 16:
        raise ComfortError(f"a PSD needs at least 16 samples, got {a.size}")
    from scipy.signal import welch  # lazy: scipy costs ~0.5 s of every hil-run's start

    return welch(a, fs=fs, nperseg=n, noverlap=n // 2, detrend="constant")


def suspension_bands(params: Mapping[str, float]) -> dict[str, dict]:
    """The body-resonance and wheel-hop bands [Hz]: one octave around the undamped natural
    frequencies sqrt(ks ku / (ks + ku) / ms) / 2 pi and sqrt((ks + ku) / mu) / 2 pi of the
    quarter car (``params`` ms, mu, ks, ku; the paper's Table 2 where one is missing)."""
    given = all(k in params for k in _TABLE2)
    p = {k: float(params.get(k, v)) for k, v in _TABLE2.items()}
    f_body = math.sqrt(p["ks"] * p["ku"] / (p["ks"] + p["ku"]) / p["ms"]) / (2 * math.pi)
    f_wheel = math.sqrt((p["ks"] + p["ku"]) / p["mu"]) / (2 * math.pi)
    source = "the plant's ms, mu, ks, ku" if given else "the paper's Table 2 vehicle"
    return {name: {"f_hz": round(f, 3), "from_hz": round(f / math.sqrt(2), 3),
                   "to_hz": round(f * math.sqrt(2), 3), "source": source}
            for name, f in (("body", f_body), ("wheel_hop", f_wheel))}


def band_rms(f: np.ndarray, psd: np.ndarray, lo: float, hi: float) -> float:
    """RMS [u] of the part of a one-sided PSD [u^2/Hz] between ``lo`` and ``hi`` [Hz]."""
    mask = (f >= lo) & (f <= hi)
    if np.count_nonzero(mask) < 2:
        raise ComfortError(f"the PSD has fewer than two lines in {lo:g}..{hi:g} Hz; the "
                           "record is too short for this band")
    p, x = psd[mask], f[mask]
    return float(math.sqrt(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(x))))  # trapezoidal rule


def run_spectra(channels: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """PSDs of :data:`SPECTRUM_SIGNALS` of one record: ``f`` [Hz] and one array per signal
    [unit^2/Hz]; {} when the record is too short."""
    t = np.asarray(channels["t"], float)
    if t.size < 16 or t[-1] <= t[0]:
        return {}
    fs = (t.size - 1) / float(t[-1] - t[0])
    out: dict[str, np.ndarray] = {}
    for name in SPECTRUM_SIGNALS:
        x = np.asarray(channels.get(name, []), float)
        if x.size != t.size or not np.all(np.isfinite(x)):
            continue
        out["f"], out[name] = welch_psd(x, fs)
    return out


def _band_part(run: Mapping[str, np.ndarray], base: Mapping[str, np.ndarray] | None,
               bands: Mapping[str, dict]) -> dict:
    """Band RMS of each signal in each band, for the run and the passive damper baseline."""
    out: dict[str, dict] = {}
    for name in SPECTRUM_SIGNALS:
        if name not in run:
            continue
        out[name] = {}
        for band, b in bands.items():
            try:
                entry = {"run": band_rms(run["f"], run[name], b["from_hz"], b["to_hz"])}
                if base is not None and name in base:
                    entry[PASSIVE_DAMPER] = band_rms(base["f"], base[name], b["from_hz"],
                                                     b["to_hz"])
                    entry["change_percent"] = 100.0 * (entry["run"] / entry[PASSIVE_DAMPER]
                                                       - 1.0)
            except ComfortError:
                entry = {"run": None}
            out[name][band] = entry
    return out


def spectra_summary(folder: Path, channels: Mapping[str, np.ndarray],
                    baseline: Mapping[str, np.ndarray] | None,
                    params: Mapping[str, float]) -> dict:
    """The ``psd`` part of a random-road run's summary; writes ``folder/psd.csv``."""
    run = run_spectra(channels)
    if not run:
        return {"note": "the record is too short for a PSD"}
    base = run_spectra(baseline) if baseline is not None else None
    bands = suspension_bands(params)
    _write_csv(Path(folder) / PSD_NAME, run, base or None)
    t = np.asarray(channels["t"], float)
    fs = (t.size - 1) / float(t[-1] - t[0])
    n, segments = welch_segments(t.size, fs)
    segment_s = round(n / fs, 6)
    out = {"file": PSD_NAME,
           "method": (f"Welch, Hann, {segment_s:g} s segments, half overlap, {segments} "
                      f"averaged"),
           "segments": segments, "segment_s": segment_s,
           "resolution_hz": float(run["f"][1] - run["f"][0]), "bands": bands,
           "band_rms": _band_part(run, base or None, bands),
           "peak_hz": {name: float(run["f"][1:][np.argmax(run[name][1:])])
                       for name in SPECTRUM_SIGNALS if name in run}}
    if segments < MIN_SEGMENTS:
        needed = SEGMENT_S * (1 + (MIN_SEGMENTS - 1) / 2)
        out["warning"] = (f"the PSD averages {segments} Welch segment(s) of {segment_s:g} s (a "
                          f"{t[-1] - t[0]:.3g} s record): each of its lines scatters by about "
                          f"{100 / math.sqrt(segments):.0f} % and the band RMS are made of "
                          f"them; {MIN_SEGMENTS} segments need {needed:g} s (--duration)")
    return out


def _write_csv(path: Path, run: Mapping[str, np.ndarray],
               base: Mapping[str, np.ndarray] | None) -> None:
    keep = run["f"] <= _CSV_MAX_HZ
    columns, header = [run["f"][keep]], ["f [Hz]"]
    for label, spectra in (("", run), (f"{LABELS[PASSIVE_DAMPER]} ", base)):
        if spectra is None:
            continue
        for name, unit in SPECTRUM_SIGNALS.items():
            if name in spectra and spectra[name].size == run["f"].size:
                columns.append(spectra[name][keep])
                header.append(f"{label}{name} PSD [({unit})^2/Hz]")
    np.savetxt(path, np.column_stack(columns), delimiter=",", header=",".join(header),
               comments="", fmt="%.6g")
