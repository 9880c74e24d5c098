"""What the commands share: reading the flags several of them take into the experiments'
requests (each check written once, here), the output folder, a progress bar, and the notes
they print."""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Iterable, Sequence

from tqdm import tqdm

from ..core.activation import methods as registered_methods
from ..core.controller import BOUND_GROWTH, REGRESSION_RADIUS
from ..errors import DataError, HmmrError, OutputError
from ..experiments.reproduce import FAR, ModelRequest, far_runs
from ..limits import MAX_SEED
from ..output.files import clear_stale_stages, earlier_run, replaced_note
from ..scenario import Scenario, shadowing_note


def chosen_methods(args) -> tuple[str, ...]:
    """``--method``, each once in the order given (default: every registered method)."""
    return tuple(dict.fromkeys(args.method)) if args.method else registered_methods()


def seed_range(args, first: int) -> tuple[int, ...]:
    """``--seeds`` seeds from ``--seed`` (default ``first``); past :data:`MAX_SEED` a one-line error."""
    first = first if args.seed is None else args.seed
    if first + args.seeds - 1 > MAX_SEED:
        raise DataError(f"--seed {first} with --seeds {args.seeds}: the last seed would be {first + args.seeds - 1}; "
                        f"seeds go up to {MAX_SEED} (below 2^32)")
    return tuple(range(first, first + args.seeds))


def out_dir(args, name: str) -> Path:
    """``--out``, or ``results/<name>``, locked for the rest of the command (:func:`hold`)."""
    return hold(args, Path(args.out) if args.out else Path("results") / name)


def hold(args, folder: Path) -> Path:
    """Take the lock on the output ``folder`` until the command ends (``args.output_locks``, the
    command's :class:`~hmmr_bullet.output.lock.OutputLocks`); returns it. Another run writing
    into it: a one-line :class:`~hmmr_bullet.errors.OutputError` naming its pid. A command
    takes it before its work, so that a second run is refused at once. Holding it, the
    command removes what a killed run left staged there (a sim stages its set while the arm runs)."""
    if folder.is_dir() and folder.resolve() == Path(folder.resolve().anchor):  # "/": files among the system's
        raise OutputError(f"--out {folder}: the filesystem's root; give a folder of the run's own")
    args.output_locks.hold(folder)
    clear_stale_stages(folder)
    return folder


def load_scenario(name: str) -> Scenario:
    """``Scenario.load(name)``, saying so when a file in ``./scenarios`` stands in for the
    shipped scenario of that name."""
    note = shadowing_note(name)
    if note:
        print(f"note: {note}")
    return Scenario.load(name)


def scenario_or_model(args, model_flags: tuple[str, ...]) -> tuple[Scenario | None, ModelRequest | None]:
    """A command that runs a scenario or a saved model (``reproduce``, ``sim``): exactly one of
    them; ``model_flags`` (``--start`` ...) only with ``--model``, ``--seed`` only without.
    Returns the scenario (loaded) or the model request, the other None."""
    if (args.scenario is None) == (args.model is None):
        raise HmmrError(f"{args.command} needs exactly one of a scenario or --model FILE")
    if args.model is None:
        if any(getattr(args, f[2:].replace("-", "_")) is not None for f in model_flags):
            raise HmmrError(f"{', '.join(model_flags[:-1])} and {model_flags[-1]} go with --model; "
                            "a scenario brings its own")
        return load_scenario(args.scenario), None
    if args.seed is not None:
        raise HmmrError("--seed has no effect with --model (the model is already fitted)")
    if not args.start:
        raise HmmrError("--model needs --start X Y [Z], a start point")
    starts = args.start if isinstance(args.start[0], list) else [args.start]  # sim's --start repeats
    return None, ModelRequest(args.model, tuple(tuple(s) for s in starts), args.steps, getattr(args, "demos", None))


def replacing(out: Path, entries: Sequence[str], index: str | None = None) -> Callable[[], None]:
    """Read, before a command writes its set ``entries`` into ``out``, which run they hold (as
    the set's results JSON ``index`` says: default, the first entry); the function returned
    prints, once the set is written, a note if it replaced another run's (nothing is replaced
    silently)."""
    index = out / (index or entries[0])
    before = earlier_run(index, entries)

    def say() -> None:
        note = replaced_note(before, index)
        if note:
            print(f"note: {note}")

    return say


def progress_bar(args, total: int, desc: str, unit: str) -> tqdm:
    """A tqdm bar on a terminal (none in a pipe, none with ``--no-progress``)."""
    return tqdm(total=total, desc=desc, unit=unit, leave=False, disable=True if args.no_progress else None)


def wrote(paths: Iterable) -> str:
    """Paths as a comma-separated list."""
    return ", ".join(str(p) for p in paths)


def note_bound(rows: list[dict], csv: str) -> None:
    """Say so when a reproduction was stopped on the demonstrations' bound (``bound_steps``)."""
    stopped = [r for r in rows if r.get("bound_steps")]
    if stopped:
        r = stopped[0]
        print(f"note: {len(stopped)} run(s) were stopped at the bound (the demonstrations' box grown by "
              f"{BOUND_GROWTH:g}x its size) for {sum(r['bound_steps'] for r in stopped)} steps in all (e.g. "
              f"{r['method']} from {r.get('start', 'the start')}; bound_steps in {csv}): the start is far from the "
              f"demonstrations, or the model extrapolates there")


def note_off_states(rows: list[dict]) -> None:
    """Say so when a saved model's reproduction ended beyond the regression's radius from every
    state (``off_states``): it came to rest, or ran, where nothing was demonstrated."""
    off = [r for r in rows if r["off_states"] > REGRESSION_RADIUS]
    if off:
        r = max(off, key=lambda r: r["off_states"])
        print(f"note: {len(off)} run(s) ended more than {REGRESSION_RADIUS:g} standard deviations from every HMM "
              f"state (e.g. {r['method']}: {r['off_states']:.1f}), where nothing was demonstrated: the start is "
              f"far from the demonstrations, or the model has a rest point off them")


def note_far(rows: list[dict], sc: Scenario) -> None:
    """Say so when a run ended far from every goal (a start far from the data)."""
    far = far_runs(rows, sc)
    if far:
        print(f"note: {len(far)} run(s) ended more than {FAR:g}x the scenario's size from the goal "
              f"(e.g. {far[0]['method']} from {far[0]['start']}); is the start far from the demonstrations?")
