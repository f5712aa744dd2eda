"""Special files through every sub-command that reads a mission or terrain path (issue 14): FIFOs,
sockets, devices, symlink loops, folders, sparse giants — as the file itself, through `use` and
through `terrain "FILE"`.  Each must end at once with a clear error: exit 1, no traceback, no hang."""

from __future__ import annotations

from fuzzkit import assert_clean, run_cli, run_cli_many

# special files whose content is a valid mission (root reads mode-000 files): not run as missions
RUNNABLE = {"unreadable"}


def test_fuzz_special_files_as_missions(tmp_path, special_files):
    sp = special_files(".r7")
    cases = []
    for name, path in sp.items():
        cases += [["check", str(path)], ["compile", str(path)], ["compile", str(path), "--dump", "tokens"],
                  ["compile", str(path), "--dump", "ast"]]
        if name not in RUNNABLE:
            cases += [["run", str(path), "-o", str(tmp_path / "run")],
                      ["batch", str(path), "--seeds", "0", "--out", str(tmp_path / "batch")]]
    results = run_cli_many(cases, cwd=tmp_path, case_timeout=15)
    for r in results:
        lenient = "unreadable" in r.args[1] or "tokens" in r.args  # lexing an empty file is no error
        assert_clean(r, codes=(0, 1) if lenient else (1,))
        if not lenient:
            assert "error" in r.stderr


def test_fuzz_special_files_through_use_and_terrain(tmp_path, special_files):
    sp = special_files(".r7")
    toml = special_files(".toml")
    cases = []
    for name, path in sp.items():
        m = tmp_path / f"use_{name}.r7"
        m.write_text(f'mission "t"\nuse "{path}"\nlocalize\n')  # absolute: refused by the folder rule
        rel = tmp_path / sp["fifo"].parent.name / f"use_rel_{name}.r7"
        rel.write_text(f'mission "t"\nuse "{path.name}"\nlocalize\n')  # inside: refused for what it is
        cases += [["check", str(m)], ["check", str(rel)]]
    for name, path in toml.items():
        m = path.parent / f"terrain_{name}.r7"
        m.write_text(f'mission "t"\nterrain "{path.name}"\nlocalize\n')
        cases += [["check", str(m)], ["compile", str(m), "--dump", "checked"]]
    results = run_cli_many(cases, cwd=tmp_path, case_timeout=15)
    for r in results:
        ok_content = any(k in r.args[1] for k in ("use_rel_unreadable", "use_unreadable", "use_rel_empty", "use_rel_dev_null",
                                                  "terrain_empty"))
        assert_clean(r, codes=(0, 1) if ok_content else (1,))


def test_fuzz_special_files_as_terrains(tmp_path, special_files):
    toml = special_files(".toml")
    cases = []
    for name, path in toml.items():
        if name in ("empty", "dev_null"):  # an empty terrain file is valid (every key has a default)
            continue
        cases += [["terrain", str(path), "-o", str(tmp_path / "t")],
                  ["run", "missions/dig.r7", "--terrain", str(path), "-o", str(tmp_path / "r")],
                  ["batch", "missions/dig.r7", "--terrains", str(path), "--seeds", "0", "--out", str(tmp_path / "b")]]
    for r in run_cli_many(cases, case_timeout=15):
        assert_clean(r, codes=(1,))


def test_fuzz_real_process_on_a_fifo_and_dev_zero(special_files):
    """The two that hung or ran out of memory (issue 14), each in a process of its own with the
    timeout and the memory bound of the frame."""
    sp = special_files(".r7")
    for args in (["check", str(sp["fifo"]), str(sp["dev_zero"]), "missions/dig.r7"], ["batch", "/dev/zero"]):
        r = assert_clean(run_cli(args, timeout=30), codes=(1,))
        assert "error" in r.stderr
    r = run_cli(["check", str(sp["fifo"]), "missions/dig.r7"])
    assert "checked 2 files: 1 error" in r.stderr
