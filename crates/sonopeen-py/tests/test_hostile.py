"""Untrusted definitions and recordings stay inside their output folder (issue 33).

Hostile names at every entry point that turns a name into a path: the pipeline runner,
`plan`, the Snakemake export (and the exported workflow itself, dry-run, on a pipeline.json
edited by hand), `sonopeen run`, `sonopeen-analyse report`, a recording crafted to carry a
hostile part name, and the Python package. Each is refused with its key; afterwards the
listing of the temporary folder's parent (everything outside the work folder) is what it
was before, and nothing appeared where the names point.

Snakemake is $SONOPEEN_SNAKEMAKE (CI installs it); where it is not set outside CI the
dry run is reported as not run."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

import sonopeen

ROOT = Path(__file__).resolve().parents[3]
BIN = Path(os.environ.get("SONOPEEN_BIN_DIR") or Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target")) / "release")

# As they are meant, and each as a TOML basic string.
HOSTILE = ["..", ".", "../../../../evil", "../../../../../../tmp/sonopeen-evil", "/tmp/sonopeen-evil-abs", "a/b", "a\\b", "a\0b", "a\nb", "-rf", ".hidden", "x" * 10_000, "ｅｖｉｌ", "pіn", "a∕b", ""]


def toml_string(s):
    return json.dumps(s, ensure_ascii=False)  # a JSON string is a TOML basic string


def tool(name):
    path = BIN / name
    if not path.exists():
        pytest.fail(f"{path} is not built: cargo build --release (or set SONOPEEN_BIN_DIR)")
    return str(path)


def listing(top, skip):
    """Every path under `top` but those under `skip`, with its size."""
    out = set()
    for dirpath, dirs, files in os.walk(top):
        if Path(dirpath) == skip:
            dirs[:] = []
            continue
        for f in dirs + files:
            p = Path(dirpath) / f
            if p != skip:
                out.add((str(p.relative_to(top)), p.stat().st_size if p.is_file() else -1))
    return out


WATCHED = [Path("/tmp/sonopeen-evil"), Path("/tmp/sonopeen-evil-abs"), Path("/tmp/tmp")]


@pytest.fixture
def sandbox(tmp_path):
    """tmp/a/b/c/work: four levels, so that `../../../../evil` from a pipeline's out/runs
    lands in tmp/a, which the listing sees. Asserts on exit that nothing outside work/
    changed and that nothing appeared at the watched absolute paths."""
    work = tmp_path / "a" / "b" / "c" / "work"
    work.mkdir(parents=True)
    before = listing(tmp_path, work)
    watched = {p: p.exists() for p in WATCHED}
    yield work
    assert listing(tmp_path, work) == before, "files appeared outside the work folder"
    for p, existed in watched.items():
        assert p.exists() == existed, f"{p} appeared"


def run(*args, cwd):
    return subprocess.run([str(a) for a in args], cwd=cwd, capture_output=True, text=True, timeout=120)


def refused(result, key):
    assert result.returncode != 0, f"accepted: {result.stdout} {result.stderr}"
    assert key in result.stderr, f"`{key}` not in: {result.stderr}"
    assert "panicked" not in result.stderr, result.stderr
    assert len(result.stderr) < 4000, "a long name is shortened"


PIPELINES = {
    "`name`": lambda h: f"name = {h}\n[[runs]]\nname = \"r\"\npreset = \"table1-n50\"\n",
    "`runs[0].name`": lambda h: f"name = \"x\"\n[[runs]]\nname = {h}\npreset = \"table1-n50\"\n",
    "`sweeps[0].name`": lambda h: f"name = \"x\"\n[[sweeps]]\nname = {h}\npreset = \"table1-n50\"\nkey = \"run.seed\"\nvalues = [1]\n",
    "`analyses[0].name`": lambda h: f"name = \"x\"\n[[runs]]\nname = \"r\"\npreset = \"table1-n50\"\n[[analyses]]\nname = {h}\nruns = [\"r\"]\n",
    "`report.figures[0].file`": lambda h: f"name = \"x\"\n[[runs]]\nname = \"r\"\npreset = \"table1-n50\"\n[report]\ntitle = \"t\"\n[[report.figures]]\nanalysis = \"a\"\nfile = {h}\ncaption = \"c\"\n",
}


def test_hostile_pipelines_are_refused_by_run_plan_and_export(sandbox):
    p = sandbox / "p"
    p.mkdir()
    checked = 0
    for key, make in PIPELINES.items():
        for h in HOSTILE:
            if key == "`report.figures[0].file`" and h == "a/b":
                continue  # a path inside the analysis' folder, names joined by `/`: allowed
            (p / "pipeline.toml").write_text(make(toml_string(h)))
            refused(run(tool("sonopeen-pipeline"), "run", p, "--jobs", "1", cwd=sandbox), key)
            refused(run(tool("sonopeen-pipeline"), "plan", p, cwd=sandbox), key)
            refused(run(tool("sonopeen-pipeline"), "export", p, "--snakemake", p / "smk", cwd=sandbox), key)
            assert not (p / "out").exists() and not (p / "smk").exists()
            checked += 3
    # A sweep's value becomes part of its runs' names.
    for h in ["../../../../evil", "/tmp/sonopeen-evil-abs", "a b", "x" * 200]:
        (p / "pipeline.toml").write_text(f"name = \"x\"\n[[sweeps]]\nname = \"s\"\npreset = \"table1-n50\"\nkey = \"sonotrode.waveform\"\nvalues = [{toml_string(h)}]\n")
        refused(run(tool("sonopeen-pipeline"), "plan", p, cwd=sandbox), "`sweeps[0]: the run name it generates")
        checked += 1
    assert checked == 3 * (len(PIPELINES) * len(HOSTILE) - 1) + 4


def test_an_edited_pipeline_json_is_refused_by_the_workflow_itself(sandbox):
    snakemake = os.environ.get("SONOPEEN_SNAKEMAKE")
    if not snakemake:
        if os.environ.get("CI"):
            pytest.fail("CI sets SONOPEEN_SNAKEMAKE for this test")
        pytest.skip("SONOPEEN_SNAKEMAKE is not set: the exported workflow's own checks are not run")
    p = sandbox / "p"
    p.mkdir()
    (p / "pipeline.toml").write_text("name = \"x\"\n[[runs]]\nname = \"r\"\npreset = \"table1-n50\"\nset = [\"run.duration_s=0.1\"]\n[[analyses]]\nname = \"a\"\nruns = [\"r\"]\n")
    assert run(tool("sonopeen-pipeline"), "export", p, "--snakemake", p / "smk", "--bin", BIN, cwd=sandbox).returncode == 0
    original = (p / "smk" / "pipeline.json").read_text()
    assert run(snakemake, "-n", "-s", p / "smk" / "Snakefile", "--cores", "1", "--quiet", cwd=p).returncode == 0
    stem = next(iter(json.loads(original)["runs"]))
    edits = {
        "invalid `runs`": lambda w: w["runs"].update({"../../../../evil": w["runs"].pop(stem)}),
        "invalid `analyses`": lambda w: w["analyses"].update({"../../../../evil": w["analyses"].pop("a")}),
        "invalid `analyses.a.names[0]`": lambda w: w["analyses"]["a"]["names"].__setitem__(0, "../x"),
        "invalid `analyses.a.inputs[0]`": lambda w: w["analyses"]["a"]["inputs"].__setitem__(0, "/tmp/sonopeen-evil.mcap"),
        "invalid `analyses.a.args[0]`": lambda w: w["analyses"]["a"]["args"].insert(0, "--out=/tmp/sonopeen-evil"),
        "invalid `targets[1]`": lambda w: w["targets"].insert(1, "../../../../evil.mcap"),
        "invalid `runs.": lambda w: w["runs"][stem].update({"name": "-rf"}),
    }
    for needle, edit in edits.items():
        w = json.loads(original)
        edit(w)
        (p / "smk" / "pipeline.json").write_text(json.dumps(w))
        r = run(snakemake, "-n", "-s", p / "smk" / "Snakefile", "--cores", "1", cwd=p)
        assert r.returncode != 0 and needle in r.stdout + r.stderr, f"{needle}: {r.stdout} {r.stderr}"
    shutil.rmtree(p / ".snakemake", ignore_errors=True)


def tetra_config(dir, name):
    (dir / "tetra.obj").write_text("v -5 -5 10\nv 5 -5 10\nv 0 5 10\nv 0 0 20\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n")
    text = (ROOT / "data" / "presets" / "table1-n50.toml").read_text()
    text = text[text.index("[domain]"):]
    config = dir / "part.toml"
    config.write_text(text + f"\n[[parts]]\nname = {toml_string(name)}\nmesh = \"tetra.obj\"\nunit = \"mm\"\nrestitution = {{ law = \"constant\", c = 0.8 }}\n")
    return config


def craft(good, bad, name, hostile):
    """`good` with its part's name replaced by `hostile` (of the same length) in the
    recorded configuration, and the data section's CRC cleared (0: not computed, as MCAP
    allows): the file a stranger could hand over."""
    data = bytearray(good.read_bytes())
    old, new = f'name = "{name}"'.encode(), f'name = "{hostile}"'.encode()
    assert len(old) == len(new) and data.count(old) == 1
    data = data.replace(old, new)
    # Footer: opcode, length, summary_start, summary_offset_start, summary_crc, then magic.
    footer = len(data) - 8 - 29
    summary_start = int.from_bytes(data[footer + 9:footer + 17], "little")
    data_end = summary_start - 13
    assert data[data_end] == 0x0F, "the data end record before the summary"
    data[data_end + 9:data_end + 13] = bytes(4)
    bad.write_bytes(bytes(data))


def test_hostile_part_names_and_crafted_recordings_are_refused_everywhere(sandbox):
    for h in HOSTILE:
        config = tetra_config(sandbox, h)
        refused(run(tool("sonopeen"), "run", "--config", config, "--duration", "0.01", "--quiet", "--out", sandbox / "x.mcap", cwd=sandbox), "`parts[0].name`")
        with pytest.raises(sonopeen.SonopeenError, match=r"`parts\[0\]\.name`"):
            sonopeen.run(config=config, duration=0.01, out=sandbox / "x.mcap", progress=False)
        assert not (sandbox / "x.mcap").exists()
    # A real recording, then the same with its part renamed `../../x3` in its configuration.
    good, bad = sandbox / "good.mcap", sandbox / "crafted.mcap"
    config = tetra_config(sandbox, "tetra-x3")
    assert run(tool("sonopeen"), "run", "--config", config, "--set", "shot.count=20", "--set", "run.warmup_s=0", "--duration", "0.05", "--quiet", "--out", good, cwd=sandbox).returncode == 0
    for hostile in ["../../x3", "/tmp/xx3", "a\\nb\\n"[:8].ljust(8, "x")]:
        craft(good, bad, "tetra-x3", hostile)
        refused(run(tool("sonopeen-analyse"), "report", bad, "--out", sandbox / "out", "--quiet", cwd=sandbox), "`parts[0].name`")
        refused(run(tool("sonopeen-analyse"), "tables", bad, "--out", sandbox / "out", cwd=sandbox), "`parts[0].name`")
        refused(run(tool("sonopeen"), "info", bad, cwd=sandbox), "`parts[0].name`")
        with pytest.raises(sonopeen.SonopeenError, match=r"`parts\[0\]\.name`"):
            sonopeen.analyse(bad)
        assert not (sandbox / "out").exists()
    # The good one still reads, and `--name` is checked as a folder name.
    assert sonopeen.analyse(good).tables["part_tetra-x3_triangles"].height == 4
    for h in HOSTILE:
        if "\0" in h:
            continue  # no command line can carry a NUL
        refused(run(tool("sonopeen-analyse"), "report", good, f"--name={h}", "--out", sandbox / "out", "--quiet", cwd=sandbox), "`--name`")
    assert not (sandbox / "out").exists()
