#!/usr/bin/env python3
"""A seeded random campaign over every crossid subcommand: hostile option values and broken
input files, each run checked from outside.

Each case runs one subcommand with options drawn from its own --help (values from pools of
extreme, non-finite, negative, huge and malformed numbers and of junk names) and with input files
drawn from a pool of valid, corrupted and odd files (binary, empty, a device, a FIFO, a folder,
missing). A case fails when the program
  - ends by a signal or with an exit status other than 0, 1, 2 or 3 (a negative verdict),
  - runs longer than --timeout seconds or peaks above --max-rss-mb of memory,
  - fails (status 1) without a one-line message that names one of the files it was given,
  - prints "internal error" or a usage error (status 2) without saying what was wrong.
The summary line is "N passed, M failed"; the exit status is 1 when a case failed.

  python3 tests/campaign/campaign.py --exe build/apps/crossid/crossid --cases 2500 --seed 1
"""
import argparse
import os
import random
import re
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
import zlib

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DATA = os.path.join(ROOT, "data")
# The third-party logs beside the repository; a clone without them runs too (fewer seeds).
SHARED = os.environ.get("CROSSID_SHARED_DIR") or os.path.join(os.path.dirname(ROOT), "shared")
SKIPPED = []

NUMBERS = ["0", "-1", "1", "2", "0.5", "1e-300", "1e308", "-1e308", "nan", "-nan", "inf", "-inf", "1e9", "1e7",
           "18446744073709551616", "99999999999", "abc", "", "0x10", "1,5", "--", "5", "50", "0.02", "3"]
NAMES = ["p", "q", "r", "ua", "ue", "phi", "u", "t", "nosuch", "", "a,b", "\u00e9", "roll", "pitch", "yaw",
         "hover", "cruise", "setpoint", "trim", "none", "mean", "linear", "px4", "betaflight", "auto"]
RANGES = ["1:5", "5:1", ":", "1:", ":3", "nan:1", "0:1e308", "-inf:inf", "abc", "1:1", "0:0.1", "3:19"]


def make_inputs(work, rng):
    """The file pool: name -> path, grouped by what a command expects."""
    files = {"log": [], "vehicle": [], "rig": [], "photos": [], "csv": [], "ulog": [], "bin": [], "bbl": [], "odd": [],
             "manifest": [], "db": []}
    sample = os.path.join(DATA, "flights", "sample.log")
    text = open(sample).read()
    lines = text.split("\n")

    def put(kind, name, content, binary=False):
        p = os.path.join(work, name)
        with open(p, "wb" if binary else "w") as f:
            f.write(content)
        files[kind].append(p)

    shutil.copy(sample, os.path.join(work, "good.log"))
    files["log"].append(os.path.join(work, "good.log"))
    for name in ("cruise_roll_est.log", "hover_pitch_est.log", "throttle_est.log", "trim_hover.log"):
        shutil.copy(os.path.join(DATA, "flights", name), os.path.join(work, name))
        files["log"].append(os.path.join(work, name))
    head = [l for l in lines if l.startswith("#")]
    body = [l for l in lines if l and not l.startswith("#")]
    put("log", "empty.log", "")
    put("log", "header_only.log", "\n".join(head) + "\n")
    put("log", "one_row.log", "\n".join(head + body[:1]) + "\n")
    put("log", "cut.log", text[: len(text) // 2])
    put("log", "binary.log", bytes(rng.getrandbits(8) for _ in range(4096)), binary=True)
    put("log", "nan.log", "\n".join(head + [re.sub(r"\S+", "nan", l) if i % 7 == 0 else l
                                            for i, l in enumerate(body)]) + "\n")
    put("log", "backwards.log", "\n".join(head + list(reversed(body))) + "\n")
    put("log", "same_time.log", "\n".join(head + ["0 " + l.split(" ", 1)[1] for l in body]) + "\n")
    put("log", "huge.log", "\n".join(head + [re.sub(r"-?\d+\.\d+", "1e308", l) for l in body]) + "\n")
    put("log", "wide.log", "\n".join(head + [l + " 1" for l in body]) + "\n")
    for k in range(4):  # random byte corruption of a valid log
        b = bytearray(text.encode())
        for _ in range(rng.randint(1, 40)):
            b[rng.randrange(len(b))] = rng.getrandbits(8)
        put("log", f"corrupt{k}.log", bytes(b), binary=True)

    vtext = open(os.path.join(DATA, "vehicles", "thesis.yaml")).read()
    put("vehicle", "good.yaml", vtext)
    vlines = vtext.split("\n")
    for k in range(6):
        v = list(vlines)
        for _ in range(rng.randint(1, 4)):
            i = rng.randrange(len(v))
            v[i] = re.sub(r"-?\d+(\.\d+)?", rng.choice(["nan", "1e308", "-1", "abc", "[1]", "{a: 1}", ".inf"]), v[i], 1)
        put("vehicle", f"bad{k}.yaml", "\n".join(v))
    put("vehicle", "dup.yaml", vtext + "vehicle: {mass: 2}\n")
    put("vehicle", "twodoc.yaml", vtext + "---\nvehicle: {mass: 2}\n")
    put("vehicle", "list.yaml", "- 1\n- 2\n")
    put("vehicle", "notyaml.yaml", "{{{: [\n")
    put("vehicle", "minimal.yaml", "format: crossid-params/1\nvehicle: {mass: 1.37, arm_length: 0.325}\n")

    for kind, src in (("rig", "rig.yaml"), ("photos", "photos.yaml")):
        t = open(os.path.join(DATA, "ground", src)).read()
        put(kind, "good_" + src, t)
        for k in range(4):
            tl = t.split("\n")
            i = rng.randrange(len(tl))
            tl[i] = re.sub(r"-?\d+(\.\d+)?", rng.choice(["nan", "1e200", "-1", "x", "[]", "0"]), tl[i], 1)
            put(kind, f"bad{k}_" + src, "\n".join(tl))
    for src in ("thrust_stand.csv", "step.csv"):
        t = open(os.path.join(DATA, "ground", src)).read()
        put("csv", "good_" + src, t)
        tl = t.split("\n")
        put("csv", "short_" + src, "\n".join(tl[:3]) + "\n")
        put("csv", "swap_" + src, "\n".join(tl[:1] + list(reversed(tl[1:]))) + "\n")
    bf = "loopIteration,time (us),gyroADC[0],gyroADC[1],gyroADC[2],setpoint[0],setpoint[1],setpoint[2]\n"
    put("csv", "bf_one.csv", bf + "0,1000,1,2,3,1,2,3\n")
    put("csv", "bf_same.csv", bf + "".join(f"{i},1000,1,2,3,1,2,3\n" for i in range(5)))
    put("csv", "bf_gap.csv", bf + "".join(f"{i},{1000 * i},1,2,3,1,2,3\n" for i in range(10)) + "10,10000001000,1,2,3,1,2,3\n")
    put("csv", "bf_ok.csv", bf + "".join(f"{i},{500 * i},{i % 7},2,3,1,2,3\n" for i in range(400)))
    put("csv", "bf_text.csv", bf.replace("\n", ",flightModeFlags (flags)\n") +
        "".join(f"{i},{500 * i},1,2,3,1,2,3,ANGLE_MODE\n" for i in range(50)))
    ulog = b"ULog\x01\x12\x35\x01" + bytes(8)
    put("ulog", "header.ulg", ulog, binary=True)
    for k in range(3):
        junk = bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 3000)))
        put("ulog", f"junk{k}.ulg", ulog + junk, binary=True)
    # Real logs to corrupt: the two copies data/real ships (BSD-3 and MIT/Apache, see its README)
    # always, the rest of ../shared (or $CROSSID_SHARED_DIR) when it is there.
    shared = SHARED
    real = os.path.join(shared, "data", "real")
    ulogs = [os.path.join(DATA, "real", "sample_log_small.ulg")]
    for p in ulogs:
        if os.path.exists(p):
            raw = open(p, "rb").read()
            files["ulog"].append(p)
            for k in range(3):  # a real log with a few bytes flipped, or cut short
                b = bytearray(raw)
                for _ in range(rng.randint(1, 20)):
                    b[rng.randrange(16, len(b))] = rng.getrandbits(8)
                put("ulog", f"flipped{k}.ulg", bytes(b[: rng.randint(len(b) // 2, len(b))]), binary=True)
    put("bin", "fmt_only.bin", b"\xa3\x95\x80" + bytes(86), binary=True)
    put("bin", "junk.bin", b"\xa3\x95" + bytes(rng.getrandbits(8) for _ in range(2000)), binary=True)
    ardu = os.path.join(shared, "data", "ardupilot", "arducopter-4.6.2_backend_log_80k.bin")
    sysid = os.path.join(os.path.dirname(ardu), "synthetic_systemid_roll.bin")
    if os.path.exists(sysid):
        files["bin"].append(sysid)
    if os.path.exists(ardu):
        raw = open(ardu, "rb").read()
        files["bin"].append(ardu)
        for k in range(3):  # a real log with bytes flipped, or cut short
            b = bytearray(raw)
            for _ in range(rng.randint(1, 40)):
                b[rng.randrange(0, len(b))] = rng.getrandbits(8)
            put("bin", f"flipped{k}.bin", bytes(b[: rng.randint(len(b) // 3, len(b))]), binary=True)
    else:
        SKIPPED.append(f"the real DataFlash logs ({os.path.dirname(ardu)} is absent: synthetic .bin seeds only)")
    lfile = os.path.join(DATA, "real", "LOG00037.BFL")
    multi = os.path.join(real, "gimbal-ghost", "test", "btfl_001.bbl")
    for f in (lfile, multi):
        if os.path.exists(f):
            files["bbl"].append(f)
    if not os.path.exists(multi):
        SKIPPED.append(f"the multi-log blackbox file ({multi} is absent)")
    if os.path.exists(lfile):
        raw = open(lfile, "rb").read()
        for k in range(3):  # a real blackbox log with bytes flipped, dropped or cut short
            b = bytearray(raw)
            for _ in range(rng.randint(1, 40)):
                b[rng.randrange(0, len(b))] = rng.getrandbits(8)
            del b[rng.randrange(0, len(b)) : rng.randrange(0, len(b))]
            put("bbl", f"flipped{k}.bbl", bytes(b[: rng.randint(len(b) // 3, len(b))]), binary=True)
        put("bbl", "header_only.bbl", raw[: raw.find(b"\nI") + 1], binary=True)
        # Header extremes: 300 fields, an interval of zero, a logging rate 1/0.
        hdr = raw[: raw.find(b"\nI") + 1]
        names = b",".join(b"f%d" % i for i in range(300))
        put("bbl", "wide_header.bbl", re.sub(rb"H Field I name:[^\n]*", b"H Field I name:" + names, hdr, count=1),
            binary=True)
        put("bbl", "zero_interval.bbl", re.sub(rb"H I interval:[^\n]*", b"H I interval:0", raw, count=1), binary=True)
        put("bbl", "rate_zero.bbl", re.sub(rb"H P interval:[^\n]*", b"H P interval:1/0", raw, count=1), binary=True)
    # Issue 34's generators. Hostile angle channels: one sample of phi at 1e12 rad or beyond (the phase
    # unwrapping of frf and margins looped on them).
    cols = next(l for l in head if l.startswith("# columns:")).split(":", 1)[1].split()
    iphi = cols.index("phi")
    for k, big in enumerate(("1e12", "-1e15", "1e300")):
        rows = [l.split() for l in body]
        rows[rng.randrange(len(rows))][iphi] = big
        put("log", f"angle{k}.log", "\n".join(head + [" ".join(r) for r in rows]) + "\n")

    # ULog arrays no message could hold (a 180-byte file declaring float[10000000] ran out of memory).
    def ulog_msg(kind, payload):
        return struct.pack("<H", len(payload)) + kind + payload
    for k, n in enumerate(("10000000", "1000000", "65536", "99999999999999999999", "0", "-5")):
        b = b"ULog\x01\x12\x35\x01" + struct.pack("<Q", 1000)
        b += ulog_msg(b"F", f"t:uint64_t timestamp;float[{n}] x;".encode())
        b += ulog_msg(b"A", b"\x00" + struct.pack("<H", 0) + b"t")
        b += ulog_msg(b"D", struct.pack("<H", 0) + struct.pack("<Q", 5000) + bytes(4))
        put("ulog", f"array{k}.ulg", b, binary=True)
    # gzip: a bomb (256 MiB of zeros in 256 KB) and a stream cut short, as ulog2csv / blackbox_decode CSVs.
    z = zlib.compressobj(9, zlib.DEFLATED, 31)
    chunk = bytes(1 << 20)
    bomb = b"".join(z.compress(chunk) for _ in range(256)) + z.flush()
    put("csv", "bomb.csv.gz", bomb, binary=True)
    okcsv = bf + "".join(f"{i},{500 * i},{i % 7},2,3,1,2,3\n" for i in range(4000))
    gz = zlib.compressobj(6, zlib.DEFLATED, 31)
    whole = gz.compress(okcsv.encode()) + gz.flush()
    put("csv", "bf_ok.csv.gz", whole, binary=True)
    put("csv", "bf_cut.csv.gz", whole[: len(whole) * 2 // 3], binary=True)
    # A bomb of rows (1 GB of "1,2" lines in 1 MB): refused past 100 times its size, its numbers held
    # until then within the memory bound; and a ULog of 3,000 topics (ulog --csv wrote one fsync a
    # file: 18 s).
    zr = zlib.compressobj(9, zlib.DEFLATED, 31)
    rows = b"1,2\n" * (1 << 18)
    put("csv", "rows_bomb.csv.gz", zr.compress(b"input,thrust\n") + b"".join(zr.compress(rows) for _ in range(1024))
        + zr.flush(), binary=True)
    many = b"ULog\x01\x12\x35\x01" + struct.pack("<Q", 1000)
    for t in range(3000):
        many += ulog_msg(b"F", f"t{t}:uint64_t timestamp;float x;".encode())
    for t in range(3000):
        many += ulog_msg(b"A", b"\x00" + struct.pack("<H", t) + f"t{t}".encode())
        many += ulog_msg(b"D", struct.pack("<H", t) + struct.pack("<Q", 5000 + t) + struct.pack("<f", 1.0))
    put("ulog", "many_topics.ulg", many, binary=True)
    # DataFlash FMT lies: a type named like a path, two types with one name, a length its format does
    # not fill, a format character that is none.
    def fmt_msg(type_id, length, name, fmt, cols):
        return (b"\xa3\x95\x80" + bytes([type_id, length]) + name.ljust(4, b"\0")[:4] + fmt.ljust(16, b"\0")[:16]
                + cols.ljust(64, b"\0")[:64])
    fmt_self = fmt_msg(128, 89, b"FMT", b"BBnNZ", b"Type,Length,Name,Format,Columns")
    lies = {
        "path_name.bin": fmt_msg(200, 11, b"../z", b"Q", b"TimeUS") + b"\xa3\x95\xc8" + struct.pack("<Q", 1),
        "same_name.bin": fmt_msg(200, 11, b"ABC", b"Q", b"TimeUS") + fmt_msg(201, 11, b"ABC", b"Q", b"TimeUS")
        + b"\xa3\x95\xc8" + struct.pack("<Q", 1) + b"\xa3\x95\xc9" + struct.pack("<Q", 2),
        "short_len.bin": fmt_msg(202, 4, b"SHRT", b"QQQQ", b"TimeUS,a,b,c") + b"\xa3\x95\xca" + bytes(1),
        "bad_char.bin": fmt_msg(203, 20, b"ODD", b"Q!", b"TimeUS,x") + b"\xa3\x95\xcb" + bytes(17),
    }
    for name, b in lies.items():
        put("bin", name, fmt_self + b, binary=True)
    # Fleet manifests (crossid batch): a good CSV and YAML naming the bundled rotor flights, and hostile ones.
    shutil.copy(os.path.join(DATA, "vehicles", "thesis.yaml"), os.path.join(work, "base.yaml"))
    shutil.copy(os.path.join(DATA, "flights", "rudder_est.log"), os.path.join(work, "rudder_est.log"))
    good = ("vehicle,date,log,jobs,base\nq,2026-01-02,throttle_est.log,thrust,base.yaml\n"
            "q,2026-01-02,rudder_est.log,yaw,base.yaml\nq,2026-01-03,good.log,thrust;yaw --range 1:9,base.yaml\n")
    put("manifest", "good.csv", good)
    put("manifest", "good.yaml", "base: base.yaml\nflights:\n  - {vehicle: q, date: 2026-01-02, log: throttle_est.log,"
                                 " jobs: [thrust]}\n  - {vehicle: q, date: 2026-01-02, log: rudder_est.log, jobs: yaw}\n")
    for k in range(6):  # bytes flipped, lines dropped, cut short
        b = bytearray(good.encode())
        for _ in range(rng.randint(1, 6)):
            b[rng.randrange(0, len(b))] = rng.choice(b',;"\'\n x\x00\xff-:')
        put("manifest", f"bad{k}.csv", bytes(b[: rng.randint(len(b) // 2, len(b))]), binary=True)
    put("manifest", "binary.yaml", bytes(rng.getrandbits(8) for _ in range(512)), binary=True)
    put("manifest", "anchors.yaml", "a: &a [*a]\nflights: *a\n")
    put("manifest", "empty.csv", "")
    # A pool the commands draw from is never empty: a file of each kind that is not one.
    for kind, ext in (("ulog", "ulg"), ("bin", "bin"), ("bbl", "bbl"), ("csv", "csv"), ("log", "log")):
        if not files[kind]:
            put(kind, f"empty.{ext}", "")
    fifo = os.path.join(work, "fifo")
    os.mkfifo(fifo)
    os.mkdir(os.path.join(work, "folder"))
    files["odd"] = ["/dev/zero", "/dev/null", fifo, os.path.join(work, "folder"), os.path.join(work, "missing.log")]
    return files


def parse_options(exe, command):
    """(name, takes_value) pairs from `crossid help COMMAND`."""
    out = subprocess.run([exe, "help"] + command, capture_output=True, text=True).stdout
    opts = []
    for m in re.finditer(r"^\s+(?:-\w \[ )?--([\w-]+)(?: \])?( arg)?", out, re.M):
        if m.group(1) != "help":
            opts.append((m.group(1), bool(m.group(2))))
    return opts


# What each command takes as positional inputs, and which kinds of file its options name.
COMMANDS = {
    ("info",): ["log", "bbl"], ("preprocess",): ["log"], ("segment",): ["log", "bin"], ("chirp",): [],
    ("identify", "trim"): ["log"], ("identify", "thrust"): ["log"], ("identify", "yaw"): ["log"],
    ("identify", "gyro"): ["log"], ("identify", "process"): ["log"], ("identify", "static"): ["csv"], ("simulate",): [], ("validate",): ["log"],
    ("inertia",): ["rig"], ("cg",): ["photos"], ("ulog",): ["ulog"], ("import",): ["csv", "ulog", "log", "bin", "bbl"],
    ("record",): [], ("replay",): ["log"], ("frf",): ["log"], ("step",): ["log"], ("margins",): ["log"], ("dataflash",): ["bin", "ulog"],
    ("controller",): ["bbl"], ("view",): ["log", "ulog", "bbl", "bin"], ("batch",): ["manifest", "db"],
    ("trend",): ["db"],
}
VALUE_KIND = {"params": "vehicle", "profile": "log", "fit": "log", "db": "db"}
OUTPUTS = {"output", "csv", "split", "report", "plot"}
SKIP = {"hil", "port", "baud", "servo-protocol"}  # need a real serial device


def build_case(rng, exe, command, opts, files, case_dir):
    args = [exe] + list(command)
    given = []
    kinds = COMMANDS[command]
    for _ in range(rng.choice([0, 1, 1, 1, 2])):
        pool = rng.choice([files[k] for k in kinds] + [files["odd"]]) if kinds else files["odd"]
        if rng.random() < 0.9 and kinds:
            pool = files[rng.choice(kinds)]
        p = rng.choice(pool)
        args.append(p)
        given.append(p)
    for name, takes in rng.sample(opts, k=min(len(opts), rng.randint(0, 6))):
        if name in SKIP:
            continue
        args.append("--" + name)
        if not takes:
            continue
        if name in VALUE_KIND:
            src = rng.choice(files[VALUE_KIND[name]] + files["odd"][:2])
            if VALUE_KIND[name] in ("vehicle", "db") and os.path.isfile(src):
                dst = os.path.join(case_dir, "v_" + os.path.basename(src))
                shutil.copy(src, dst)  # every case writes its own copy
                src = dst
            args.append(src)
            given.append(src)
        elif name in OUTPUTS:
            p = os.path.join(case_dir, rng.choice(["o.log", "sub/dir/o.log", "out"]))
            if rng.random() < 0.1:
                p = rng.choice(["/dev/full", files["odd"][2]])
            args.append(p)
            given.append(p)
        elif name in ("range",):
            args.append(rng.choice(RANGES))
        elif name in ("channel", "channels", "input", "output", "spectrum", "axis", "mode", "model", "scenario",
                      "detrend", "gyro-mode", "plant", "gains", "profile", "topic", "structure", "instance"):
            args.append(rng.choice(NAMES + ["chirp-roll", "trim-hover", "position-hold", "ua", "ur"]))
        else:
            args.append(rng.choice(NUMBERS))
    # Commands that need -p / -o get them most of the time, so cases reach past the usage checks.
    opt_names = {n for n, _ in opts}
    if "params" in opt_names and "--params" not in args and rng.random() < 0.8:
        dst = os.path.join(case_dir, "v.yaml")
        shutil.copy(rng.choice(files["vehicle"]), dst)
        args += ["-p", dst]
        given.append(dst)
    if "output" in opt_names and "--output" not in args and rng.random() < 0.8:
        args += ["-o", os.path.join(case_dir, "o.log")]
        given.append(os.path.join(case_dir, "o.log"))
    if command == ("simulate",) and "--duration" not in args:
        args += ["--duration", rng.choice(["1", "2", "0.5"])]
    if command in (("record",), ("replay",)):
        args += ["--port", "/dev/null", "--duration", "0.2"]
        given.append("/dev/null")
    return args, given


def run_case(args, timeout, env, case_dir):
    """Runs one case; returns (exit code or -signal, stdout, stderr, seconds, killed, peak RSS in MB)."""
    t0 = time.monotonic()
    outp, errp = os.path.join(case_dir, ".stdout"), os.path.join(case_dir, ".stderr")
    with open(outp, "wb") as fo, open(errp, "wb") as fe:
        # In the case's own folder: an output a command writes by default (`view LOG` writes LOGSTEM-view)
        # lands there, not in the folder the campaign was started from.
        proc = subprocess.Popen(args, stdout=fo, stderr=fe, stdin=subprocess.DEVNULL, env=env, start_new_session=True,
                                cwd=case_dir)
    killed = False
    while True:  # wait4 gives this child's own peak memory
        pid, status, ru = os.wait4(proc.pid, os.WNOHANG)
        if pid:
            break
        if time.monotonic() - t0 > timeout:
            os.killpg(proc.pid, signal.SIGKILL)
            pid, status, ru = os.wait4(proc.pid, 0)
            killed = True
            break
        time.sleep(0.002)
    proc.returncode = os.waitstatus_to_exitcode(status)
    secs = time.monotonic() - t0
    return proc.returncode, open(outp, "rb").read(), open(errp, "rb").read(), secs, killed, ru.ru_maxrss / 1024.0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--exe", required=True)
    ap.add_argument("--cases", type=int, default=2500)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=10.0)
    ap.add_argument("--max-rss-mb", type=float, default=500.0)
    ap.add_argument("--verbose", action="store_true")
    ap.add_argument("--commands", default="",
                    help="comma-separated subcommands to draw from (e.g. dataflash,import,frf); all by default")
    a = ap.parse_args()
    exe = os.path.abspath(a.exe)
    rng = random.Random(a.seed)
    work = tempfile.mkdtemp(prefix="crossid-campaign-")
    env = dict(os.environ, LC_ALL="C")
    try:
        files = make_inputs(work, rng)
        # Results databases (crossid trend, batch --db): a real one, and it damaged.
        db = os.path.join(work, "results.sqlite")
        subprocess.run([exe, "batch", files["manifest"][0], "--db", db], capture_output=True, check=True)
        raw = open(db, "rb").read()
        files["db"].append(db)
        for k, cut in enumerate((len(raw) // 2, 100)):
            p = os.path.join(work, f"cut{k}.sqlite")
            open(p, "wb").write(raw[:cut])
            files["db"].append(p)
        b = bytearray(raw)
        for _ in range(30):
            b[rng.randrange(100, len(b))] = rng.getrandbits(8)
        open(os.path.join(work, "flipped.sqlite"), "wb").write(bytes(b))
        files["db"] += [os.path.join(work, "flipped.sqlite"), files["manifest"][0]]
        chosen = [c for c in COMMANDS if not a.commands or " ".join(c) in a.commands.split(",") or c[0] in a.commands.split(",")]
        if not chosen:
            ap.error(f"--commands {a.commands}: none of them is a campaign command")
        opts = {c: parse_options(exe, list(c)) for c in chosen}
        # Nothing a case writes may land outside its own folder, and the shared inputs must stay as
        # they are: the work folder's files (the case folders aside) are compared after the run.
        def snapshot():
            seen = {}
            for root, dirs, names in os.walk(work):
                dirs[:] = [d for d in dirs if not (root == work and d.startswith("case"))]
                for n in names:
                    p = os.path.join(root, n)
                    try:
                        st = os.lstat(p)
                    except OSError:
                        continue
                    seen[p] = (st.st_size, st.st_mtime_ns)
            return seen
        before_files = snapshot()
        root_names = set(os.listdir(work))
        failures = []
        per_command = {}
        before = os.times()
        for k in range(a.cases):
            command = rng.choice(chosen)
            case_dir = os.path.join(work, f"case{k}")
            os.mkdir(case_dir)
            root_names.add(f"case{k}")
            args, given = build_case(rng, exe, command, opts[command], files, case_dir)
            # A vehicle file given to the case (its own copy) must be unchanged by a run that failed.
            targets = {g: open(g, "rb").read() for g in given
                       if g.startswith(case_dir) and g.endswith(".yaml") and os.path.isfile(g)}
            rc, out, err, secs, killed, rss_mb = run_case(args, a.timeout, env, case_dir)
            err_text = err.decode("utf-8", "replace")
            problems = []
            if killed:
                problems.append(f"ran over {a.timeout} s")
            elif rc < 0:
                problems.append(f"killed by signal {-rc}")
            elif rc not in (0, 1, 2, 3):
                problems.append(f"exit status {rc}")
            if rss_mb > a.max_rss_mb:
                problems.append(f"peak memory {rss_mb:.0f} MB")
            if "internal error" in err_text:
                problems.append("internal error")
            last = err_text.strip().split("\n")[-1] if err_text.strip() else ""
            if rc in (1, 3):
                if not last.startswith("crossid "):
                    problems.append("no crossid message")
                # A file it was given, or a token the option parser took as one (a value that
                # became a positional argument is a file name to the program).
                elif given and not any(g in last or os.path.basename(g) in last for g in given) and not any(
                        t in last for t in args[1:] if len(t) > 2 and not t.startswith("-")):
                    problems.append("the message names no file it was given")
            if rc == 2 and not last.startswith("crossid"):
                problems.append("a usage error without a message")
            if set(os.listdir(work)) != root_names:
                problems.append("wrote outside its folder: " + ", ".join(sorted(set(os.listdir(work)) ^ root_names)[:5]))
                root_names = set(os.listdir(work))
            if rc != 0:
                for g, content in targets.items():
                    if not os.path.isfile(g) or open(g, "rb").read() != content:
                        problems.append(f"a failed run changed {os.path.basename(g)}")
            if k % 500 == 499 or k == a.cases - 1:
                now = snapshot()
                if now != before_files:
                    changed = sorted(set(now) ^ set(before_files) | {p for p in now if p in before_files and now[p] != before_files[p]})
                    problems.append("wrote outside its folder or changed an input: " + ", ".join(changed[:5]))
                    before_files = now
            name = " ".join(command)
            per_command.setdefault(name, [0, 0])[0 if not problems else 1] += 1
            if problems:
                failures.append((args, rc, last, problems))
                if a.verbose:
                    print("FAIL", problems, " ".join(args[1:]), "->", rc, last, file=sys.stderr)
            shutil.rmtree(case_dir, ignore_errors=True)
            root_names.discard(f"case{k}")
        spent = os.times()
        for args, rc, last, problems in failures[:40]:
            print(f"  {'; '.join(problems)}: crossid {' '.join(x if x else repr(x) for x in args[1:])} -> {rc}: {last}")
        for name, (ok, bad) in sorted(per_command.items()):
            print(f"  {name:<18} {ok + bad:5d} cases, {bad} failed")
        for what in SKIPPED:
            print(f"campaign: skipped {what}")
        print(f"campaign: seed {a.seed}, {spent.children_user - before.children_user:.1f} s of CPU in the program")
        print(f"{a.cases - len(failures)} passed, {len(failures)} failed")
        return 1 if failures else 0
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
