"""The Python module against the program: every binding, results equal to the CLI's to the last
digit on the bundled campaign and the shared real logs (skipped when ../shared is absent),
exceptions for bad input, no leak over repeated calls.

  PYTHONPATH=build/python python3 -m pytest tests/python
"""

import gzip
import json
import math
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

import crossid

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
EXE = os.environ.get("CROSSID_EXE", os.path.join(ROOT, "build", "apps", "crossid", "crossid"))
SHARED = os.environ.get("CROSSID_SHARED_DIR", os.path.join(ROOT, "..", "shared"))
FLIGHTS = os.path.join(ROOT, "data", "flights")
BFL = os.path.join(ROOT, "data", "real", "LOG00037.BFL")
ULG = os.path.join(ROOT, "data", "real", "sample_log_small.ulg")
ARDU = os.path.join(SHARED, "data", "ardupilot")


def shared(path):
    p = os.path.join(SHARED, path)
    if not os.path.exists(p):
        pytest.skip(f"{p} is absent (../shared not beside the repository)")
    return p


def cli(*args, check=True):
    r = subprocess.run([EXE] + [str(a) for a in args], capture_output=True, text=True)
    if check and r.returncode not in (0, 3):
        raise AssertionError(f"crossid {' '.join(map(str, args))}: {r.returncode}: {r.stderr}")
    return r


def cli_json(*args):
    r = cli(*args, "--json")
    return json.loads(r.stdout.strip().splitlines()[-1])


def without(j, *keys):
    """The JSON without the fields that name the run's own files."""
    if isinstance(j, dict):
        return {k: without(v, *keys) for k, v in j.items() if k not in keys}
    if isinstance(j, list):
        return [without(v, *keys) for v in j]
    return j


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory):
    """The campaign's vehicle file up to the flight fits: the ground experiments and the trim, made
    by the program as scripts/demo.sh makes them."""
    d = tmp_path_factory.mktemp("vehicle")
    v = d / "vehicle.yaml"
    v.write_text("format: crossid-params/1\nvehicle: {mass: 1.37, arm_length: 0.325, drag: 0.05}\n")
    g = os.path.join(ROOT, "data", "ground")
    cli("inertia", os.path.join(g, "rig.yaml"), "-p", v)
    cli("cg", os.path.join(g, "photos.yaml"), "-p", v)
    cli("identify", "static", os.path.join(g, "thrust_stand.csv"), os.path.join(g, "step.csv"), "-p", v)
    cli("identify", "trim", os.path.join(FLIGHTS, "trim_hover.log"), "--range", "10:50", "-p", v)
    return str(v)


# ---- readers -----------------------------------------------------------------------------------


def test_read_log_equals_the_text_and_views_without_copy():
    path = os.path.join(FLIGHTS, "cruise_roll_est.log")
    d = crossid.read_log(path)
    with open(path) as f:
        header = [l for l in f if l.startswith("# columns:")][0].split(":", 1)[1].split()
    ref = np.loadtxt(path, comments="#")
    assert d.channels == header[1:]
    assert len(d) == ref.shape[0] == 6501
    np.testing.assert_array_equal(d.t, ref[:, 0])
    for k, name in enumerate(header[1:], start=1):
        np.testing.assert_array_equal(d[name], ref[:, k])
    # Views of the dataset's own memory, read-only, keeping it alive.
    p = d["p"]
    assert not p.flags.writeable and not p.flags.owndata
    assert np.shares_memory(p, d["p"])
    del d
    assert p[1] == ref[1, header.index("p")]
    assert crossid.read_log(path).units["p"] == "rad/s"
    only = crossid.read_log(path, columns=["p", "ua"])
    assert only.channels == ["p", "ua"]


def test_dataframe_and_numpy_carry_units_and_metadata():
    d = crossid.read_log(os.path.join(FLIGHTS, "cruise_roll_est.log"))
    df = d.to_dataframe()
    assert df.shape == (6501, len(d.channels))
    assert df.attrs["units"]["p"] == "rad/s" and df.attrs["metadata"]["rate_hz"] == "50"
    np.testing.assert_array_equal(df.index.to_numpy(), d.t)
    a = d.to_numpy()
    assert a.shape == (6501, 1 + len(d.channels))
    np.testing.assert_array_equal(a[:, 1 + d.channels.index("q")], d["q"])


def test_from_arrays_checks_what_a_log_reader_checks():
    t = np.arange(5) * 0.1
    d = crossid.Dataset.from_arrays(t, {"u": np.ones(5), "y": np.arange(5.0)}, {"rate_hz": "10"}, "mine")
    assert d.channels == ["u", "y"] and d.source == "mine" and d.metadata == {"rate_hz": "10"}
    with pytest.raises(crossid.Error, match="mine: channel y has 4 samples, t has 5"):
        crossid.Dataset.from_arrays(t, {"y": np.arange(4.0)}, source="mine")
    with pytest.raises(crossid.Error, match="strictly increasing"):
        crossid.Dataset.from_arrays(np.array([0, 1, 1.0]), {}, source="mine")
    with pytest.raises(crossid.Error, match="no channel nope"):
        d["nope"]


def test_from_arrays_shares_the_arrays_and_identifies_from_them_without_a_copy(vehicle):
    d0 = crossid.read_log(os.path.join(FLIGHTS, "cruise_roll_est.log"))
    t, ua, p = np.array(d0.t), np.array(d0["ua"]), np.array(d0["p"])
    before = sys.getrefcount(ua)
    d = crossid.Dataset.from_arrays(t, {"ua": ua, "p": p}, d0.metadata, "mine.log")
    # float64 and contiguous: the dataset's channels are the arrays themselves, held by a reference.
    assert np.shares_memory(d["ua"], ua) and np.shares_memory(d.t, t)
    assert sys.getrefcount(ua) == before + 1
    assert not d["ua"].flags.writeable
    # The fit reads them where they are and equals the fit of the log file.
    fit = dict(vehicle=vehicle, dry_run=True, mode="cruise", axis="roll")
    a = crossid.identify("gyro", d, **fit)
    b = crossid.identify("gyro", os.path.join(FLIGHTS, "cruise_roll_est.log"), **fit)
    assert a.json["parameters"] == b.json["parameters"]
    assert sys.getrefcount(ua) == before + 1  # the call kept no reference of its own
    del d
    assert sys.getrefcount(ua) == before  # released with the dataset
    # copy=True, or an array NumPy must convert (ints, a strided slice): the dataset's own memory.
    c = crossid.Dataset.from_arrays(t, {"ua": ua}, copy=True)
    assert not np.shares_memory(c["ua"], ua) and sys.getrefcount(ua) == before
    strided = np.repeat(ua, 2)[::2]
    s = crossid.Dataset.from_arrays(t, {"ua": strided, "n": np.arange(len(t))})
    assert not np.shares_memory(s["ua"], strided)
    np.testing.assert_array_equal(s["ua"], ua)
    assert s["n"].dtype == np.float64 and s["n"][-1] == len(t) - 1
    with pytest.raises(crossid.Error, match="mine: u: a one-dimensional array is needed"):
        crossid.Dataset.from_arrays(np.arange(3.0), {"u": np.ones((3, 2))}, source="mine")


def test_read_ulog_equals_pyulog():
    sys.path.insert(0, shared("tools/pyulog-1.2.3"))
    from pyulog import ULog
    ref = ULog(ULG)
    u = crossid.read_ulog(ULG)
    assert u.parameters == pytest.approx(ref.initial_parameters)
    assert len(u.topics) == len(ref.data_list)
    for dl in ref.data_list:
        key = dl.name if dl.multi_id == 0 else f"{dl.name}_{dl.multi_id}"
        got = u.topics[key]
        for f, v in dl.data.items():
            if f in got:
                np.testing.assert_array_equal(got[f], v.astype(np.float64), err_msg=f"{key}.{f}")


def test_read_dataflash_equals_dfreaders_csv():
    log = shared("data/ardupilot/arducopter-4.6.2_backend_log_80k.bin")
    ref = crossid.read_csv(os.path.join(ARDU, "reference", "arducopter-4.6.2_backend_log_80k.RATE.csv"))
    df = crossid.read_dataflash(log)
    for col, v in ref.items():
        np.testing.assert_array_equal(df.types["RATE"][col], v, err_msg=col)
    only = crossid.read_dataflash(log, types=["ATT"])
    assert "ATT" in only.types and "RATE" not in only.types and only.parameters == df.parameters


def test_read_blackbox_and_import_equal_the_program():
    bb = crossid.read_blackbox(BFL)
    assert bb.logs == 1 and len(bb.fields["time"]) == 16774
    assert bb.headers["Firmware revision"].startswith("Betaflight 4.2.0")
    d = crossid.import_flight(BFL)
    out = os.path.join(os.environ.get("TMPDIR", "/tmp"), f"crossid-py-{os.getpid()}.log")
    try:
        cli("import", BFL, "-o", out)
        ref = crossid.read_log(out)
    finally:
        os.remove(out)
    assert d.channels == ref.channels
    np.testing.assert_array_equal(d.t, ref.t)
    for c in d.channels:
        np.testing.assert_array_equal(d[c], ref[c], err_msg=c)


def test_read_csv_plain_and_gzip(tmp_path):
    path = os.path.join(ROOT, "data", "ground", "thrust_stand.csv")
    t = crossid.read_csv(path)
    ref = np.genfromtxt(path, delimiter=",", names=True, comments="#")
    for n in ref.dtype.names:
        np.testing.assert_array_equal(t[n], ref[n])
    gz = tmp_path / "s.csv.gz"
    gz.write_bytes(gzip.compress(open(path, "rb").read()))
    assert all(np.array_equal(crossid.read_csv(gz)[k], t[k]) for k in t)


# ---- identify: equal to the program's, from files and from memory --------------------------------

CAMPAIGN = [
    ("gyro", "hover_roll_est.log", dict(mode="hover", axis="roll", tie_poles=True)),
    ("gyro", "hover_pitch_est.log", dict(mode="hover", axis="pitch", tie_poles=True)),
    ("gyro", "hover_yaw_est.log", dict(mode="hover", axis="yaw", delay=True)),
    ("gyro", "cruise_roll_est.log", dict(mode="cruise", axis="roll", delay=True)),
    ("gyro", "cruise_pitch_est.log", dict(mode="cruise", axis="pitch", delay=True)),
    ("gyro", "cruise_yaw_est.log", dict(mode="cruise", axis="yaw", delay=True)),
    ("thrust", "throttle_est.log", {}),
    ("yaw", "rudder_est.log", {}),
    ("process", "cruise_roll_est.log", dict(input="ua", output="p", structure="P1D", name="rollp")),
    ("gyro", "cruise_roll_est.log", dict(mode="cruise", axis="roll", delay=True, domain="frequency")),
]


def args_of(options):
    out = []
    for k, v in options.items():
        flag = "--" + k.replace("_", "-")
        out += [flag] if v is True else [flag, str(v)]
    return out


@pytest.mark.parametrize("model,log,options", CAMPAIGN, ids=[f"{m}-{l}-{len(o)}" for m, l, o in CAMPAIGN])
def test_identify_equals_the_program(vehicle, model, log, options):
    path = os.path.join(FLIGHTS, log)
    ref = cli_json("identify", model, path, "-p", vehicle, "--dry-run", *args_of(options))
    got = crossid.identify(model, path, vehicle=vehicle, dry_run=True, **options)
    assert got.json == ref  # every number, to the last digit
    # From a dataset in memory: the same fit (its messages name the dataset's source, the log).
    mem = crossid.identify(model, crossid.read_log(path), vehicle=vehicle, dry_run=True, **options)
    assert without(mem.json, "experiments") == without(ref, "experiments")
    assert set(got.parameters) == set(ref["parameters"])
    for k, p in got.parameters.items():
        assert p.value == ref["parameters"][k]["value"] and p.std == ref["parameters"][k]["std"]


def test_trim_and_static_equal_the_program(vehicle, tmp_path):
    # They have no --dry-run: the program writes a copy, the module (dry_run) a copy of its own.
    copy = tmp_path / "v.yaml"
    shutil.copy(vehicle, copy)
    before = open(vehicle).read()
    trim = os.path.join(FLIGHTS, "trim_hover.log")
    ref = cli_json("identify", "trim", trim, "--range", "10:50", "-p", copy)
    got = crossid.identify("trim", trim, range=(10, 50), vehicle=vehicle, dry_run=True).json
    assert without(got, "vehicle") == without(ref, "vehicle")
    g = os.path.join(ROOT, "data", "ground")
    stand, stepf = os.path.join(g, "thrust_stand.csv"), os.path.join(g, "step.csv")
    ref = cli_json("identify", "static", stand, stepf, "-p", copy)
    got = crossid.identify("static", stand, stepf, vehicle=vehicle, dry_run=True).json
    assert without(got, "vehicle") == without(ref, "vehicle")
    assert open(vehicle).read() == before


def test_identify_writes_the_vehicle_file_as_the_program_does(vehicle, tmp_path):
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    shutil.copy(vehicle, a)
    shutil.copy(vehicle, b)
    log = os.path.join(FLIGHTS, "throttle_est.log")
    cli("identify", "thrust", log, "-p", a)
    r = crossid.identify("thrust", log, vehicle=b)
    assert r.usable and r.written
    assert a.read_text() == b.read_text()
    v = crossid.VehicleFile.load(b)
    assert v["rotor.K_f"] == r.parameters["K_f"].value


def test_identify_on_a_shared_real_flight_equals_the_program(vehicle, tmp_path):
    log = shared("data/real/ilya-epifanov-fc-blackbox/src/test-data/btfl_002.bbl")
    imported = tmp_path / "btfl.log"
    cli("import", log, "-o", imported)
    d = crossid.import_flight(log)
    for extra in ([], ["--closed-loop"]):
        opts = ["--input", "ua", "--output", "p", "--structure", "P1D", "--name", "roll"] + extra
        ref = cli_json("identify", "process", imported, "-p", vehicle, "--dry-run", *opts)
        kw = dict(input="ua", output="p", structure="P1D", name="roll", closed_loop=bool(extra))
        got = crossid.identify("process", str(imported), vehicle=vehicle, dry_run=True, **kw)
        assert got.json == ref
        mem = crossid.identify("process", d, vehicle=vehicle, dry_run=True, **kw)
        # Its messages name the dataset by its source, the .bbl it was imported from.
        renamed = json.loads(json.dumps(mem.json).replace(log, str(imported)))
        assert without(renamed, "experiments") == without(ref, "experiments")


def test_frf_step_margins_validate_preprocess_simulate_equal_the_program(vehicle, tmp_path):
    log = os.path.join(FLIGHTS, "cruise_roll_est.log")
    ref = cli_json("frf", log, "--input", "ua", "--output", "p")
    f = crossid.frf(log, input="ua", output="p")
    assert f.json == ref
    assert len(f.f_hz) == len(f.coherence) == len(ref["frequency_hz"])
    np.testing.assert_allclose(20 * np.log10(np.abs(f.h)), f.gain_db, atol=1e-9)
    assert crossid.frf(crossid.read_log(log), input="ua", output="p").json["magnitude_db"] == ref["magnitude_db"]
    ref = cli_json("step", log, "--input", "ua", "--output", "p")
    assert crossid.step(log, "ua", "p") == ref
    v = tmp_path / "v.yaml"
    shutil.copy(vehicle, v)
    cli("identify", "gyro", "--mode", "cruise", "--axis", "roll", "--delay", log, "-p", v)
    thesis = os.path.join(ROOT, "data", "vehicles", "thesis.yaml")
    assert crossid.margins(vehicle=thesis, loop="roll", gyro_mode="cruise") == cli_json(
        "margins", "-p", thesis, "--loop", "roll", "--gyro-mode", "cruise")
    val = os.path.join(FLIGHTS, "cruise_roll_val.log")
    assert crossid.validate(v, val, model="gyro-cruise-roll") == cli_json("validate", "-p", v, val, "--model",
                                                                         "gyro-cruise-roll")
    cli("preprocess", log, "-o", tmp_path / "pre.log", "--range", "5:20", "--resample", "25", "--detrend", "linear")
    pre = crossid.preprocess(log, range=(5, 20), resample=25, detrend="linear")
    ref = crossid.read_log(tmp_path / "pre.log")
    np.testing.assert_array_equal(pre["p"], ref["p"])
    cli("simulate", "-p", thesis, "--scenario", "chirp-roll", "--duration", "5", "--seed", "3", "-o",
        tmp_path / "s.log")
    sim = crossid.simulate(thesis, scenario="chirp-roll", duration=5, seed=3)
    ref = crossid.read_log(tmp_path / "s.log")
    assert sim.channels == ref.channels
    np.testing.assert_array_equal(sim["phi"], ref["phi"])


def test_the_model_simulates_and_answers_as_its_frequency_response(vehicle):
    r = crossid.identify("gyro", os.path.join(FLIGHTS, "cruise_roll_est.log"), vehicle=vehicle, dry_run=True,
                         mode="cruise", axis="roll", delay=True)
    m = r.model
    K, tau = m.parameters["K"], m.parameters["tau"]
    h = m.frequency_response([0.0, 1.0])
    assert h[0] == pytest.approx(K)
    w = 2 * math.pi
    assert h[1] == pytest.approx(K / (1 + 1j * w * tau) * np.exp(-1j * w * m.parameters["delay"]), rel=1e-12)
    # A 1 Hz sine through the model: past the transient its amplitude is |H(1 Hz)|.
    dt = 0.001
    t = np.arange(0, 5, dt)
    y = m.simulate(np.sin(w * t), dt)
    assert np.max(np.abs(y[t > 3])) == pytest.approx(abs(h[1]), rel=1e-4)
    gain, phase = m.bode([1.0])
    assert gain[0] == pytest.approx(20 * math.log10(abs(h[1])))
    p = crossid.Model("process", {"K": 2.0, "Tp1": 0.5}, structure="P1")
    np.testing.assert_allclose(p.simulate(np.ones(200), 0.01)[-1], 2 * (1 - math.exp(-1.99 / 0.5)), rtol=1e-12)
    with pytest.raises(crossid.Error, match="yaw model"):
        crossid.Model("yaw", {"d": 1.0}).frequency_response([1.0])
    with pytest.raises(crossid.Error, match="parameter Tp1 is missing"):
        crossid.Model("process", {"K": 1.0}, structure="P1").simulate([1.0], 0.1)


# ---- errors ------------------------------------------------------------------------------------


def test_errors_are_exceptions_carrying_the_programs_one_line(vehicle, tmp_path):
    with pytest.raises(crossid.Error, match=r"^nope\.log: cannot open: No such file or directory$"):
        crossid.read_log("nope.log")
    bad = tmp_path / "bad.log"
    bad.write_text("# crossid-log 1\n# columns: t u\n0 1\n0.1 x\n")
    with pytest.raises(crossid.Error, match=r"bad\.log:4:"):
        crossid.read_log(bad)
    with pytest.raises(crossid.UsageError, match="--axis must be roll, pitch or yaw"):
        crossid.identify("gyro", os.path.join(FLIGHTS, "cruise_roll_est.log"), vehicle=vehicle, dry_run=True,
                         mode="cruise", axis="rol")
    with pytest.raises(crossid.UsageError, match="unrecognised option|unrecognized option"):
        crossid.frf(os.path.join(FLIGHTS, "cruise_roll_est.log"), input="ua", output="p", windoe=3)
    with pytest.raises(crossid.Error, match="no channel"):
        crossid.frf(os.path.join(FLIGHTS, "cruise_roll_est.log"), input="ua", output="nope")
    with pytest.raises(crossid.Error, match="channel ctl_ua: cannot filter a signal with missing"):
        crossid.preprocess(os.path.join(FLIGHTS, "cruise_roll_est.log"), lowpass=5)
    with pytest.raises(crossid.Error, match="not a ULog file"):
        crossid.read_ulog(BFL)
    with pytest.raises(crossid.Error, match="has 1 logs: log must be 1 to 1"):
        crossid.read_blackbox(BFL, log=2)
    assert issubclass(crossid.UsageError, crossid.Error) and issubclass(crossid.Error, ValueError)


def test_a_vehicle_file_is_saved_only_when_valid(vehicle, tmp_path):
    v = crossid.VehicleFile.load(vehicle)
    assert v["vehicle.mass"] == 1.37
    out = tmp_path / "v.yaml"
    v.save(out)
    assert crossid.VehicleFile.load(out).data == v.data
    before = out.read_bytes()
    v.data["vehicle"]["mass"] = -1.0
    with pytest.raises(crossid.Error, match="mass"):
        v.save(out)
    assert out.read_bytes() == before
    v.data["vehicle"]["mass"] = object()
    with pytest.raises(crossid.Error, match="vehicle.mass: a vehicle file holds numbers"):
        v.save(out)


def rss_mb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def test_no_leak_over_repeated_calls(vehicle):
    path = os.path.join(FLIGHTS, "cruise_roll_est.log")
    for _ in range(5):  # warm up the allocator and the caches
        crossid.identify("gyro", crossid.read_log(path), vehicle=vehicle, dry_run=True, mode="cruise", axis="roll")
    before = rss_mb()
    for _ in range(150):
        d = crossid.read_log(path)
        crossid.identify("gyro", d, vehicle=vehicle, dry_run=True, mode="cruise", axis="roll")
        d["p"], d.to_numpy(), crossid.read_ulog(ULG), crossid.read_blackbox(BFL)
        # A dataset borrowing another's arrays, identified: every reference it takes is released.
        m = crossid.Dataset.from_arrays(d.t, {"ua": d["ua"], "p": d["p"]}, d.metadata, "m.log")
        crossid.identify("gyro", m, vehicle=vehicle, dry_run=True, mode="cruise", axis="roll")
        try:
            crossid.read_log("nope.log")
        except crossid.Error:
            pass
    grown = rss_mb() - before
    # 150 rounds of a 2 MB log, a ULog and a blackbox decode (each ~10 MB): a leak of any of them
    # would grow by hundreds of MB.
    assert grown < 30, f"grew {grown:.1f} MB over 150 calls"
