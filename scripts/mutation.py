"""Mutation testing of vibes_ros/core: which deliberate changes to the code do the tests catch?

``scripts/mutate [PATH...] [--json] [--jobs N]`` mutates each module under PATH (default: the
tracking, compensation and codec modules; estimation modules when named) with cosmic-ray, one
change at a time, and runs only the tests that cover that module. A mutant is killed when a
test fails (or the tests time out), survives when they all pass. Survivors are listed with
their line; one that no test can kill because it does not change what the code does is listed,
with the reason, in scripts/mutation_equivalent.yaml and counted apart. ``--json`` prints
``{module: {killed, survived, equivalent, score}}`` with score = killed / (killed + survived).

Work happens in copies of the tree (one per job, under a temporary folder), never in the
checkout (with ``../shared`` linked beside them where it exists, as the tests expect). The
mutated module's Numba kernels run as plain Python (NUMBA_DISABLE_JIT) unless the
module's covering tests need compiled speed: a kernel recompiled for every mutant would cost
more than the tests. cosmic-ray's session database of each module is kept in
vibes_out/mutation/ (``cr-report FILE`` reads it).

Operators: one natural replacement per operator (+ <-> -, * <-> /, // -> /, < <-> <=, > <-> >=,
== <-> !=, is <-> is not, in <-> not in, and <-> or, True <-> False, break <-> continue,
removing a unary -, not or ~, adding a not to a condition, a for loop over nothing, a number
plus one, a caught exception replaced). Left out: the other operator swaps (x + y -> x ** y,
x << y ...: mostly crashes that teach nothing, at ten times the cost) and removing a decorator
(without @kernel the same code runs in Python: equivalent by construction).
"""

import argparse
import concurrent.futures
import dataclasses
import hashlib
import json
import os
import pathlib
import queue
import re
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import yaml

ROOT = pathlib.Path(__file__).resolve().parent.parent
EQUIVALENT_FILE = ROOT / 'scripts' / 'mutation_equivalent.yaml'
SESSIONS = ROOT / 'vibes_out' / 'mutation'
SHARED = ROOT.parent / 'shared'


@dataclasses.dataclass(frozen=True)
class Target:
    """A module and the tests that cover it (fast, discriminating ones first)."""

    tests: tuple
    jit: bool = False     # True: the covering tests need compiled kernels to run in time
    #: True: kernels in other modules freeze this module's constants when they compile, and
    #: Numba's cache checks only their own source: every run compiles them anew.
    recompile: bool = False


CODEC_TESTS = ('test/core/codecs/test_evt3_codec.py', 'test/core/codecs/test_evt3_threads.py',
               'test/core/codecs/test_evt3_golden.py')
TARGETS = {
    'vibes_ros/core/tracking/haste.py': Target(('test/core/tracking/test_haste.py',)),
    'vibes_ros/core/tracking/seeding.py': Target(('test/core/tracking/test_seeding.py',),
                                                 jit=True),
    'vibes_ros/core/compensation.py': Target((
        'test/core/test_compensation.py',
        'test/core/estimation/test_refine.py::test_warped_variance_matches_its_twin',
        'test/core/estimation/test_refine.py::'
        'test_sharpness_gradient_is_the_derivative_of_the_sharpness')),
    'vibes_ros/core/compensation_evt3.py': Target(('test/core/test_compensation_evt3.py',),
                                                  jit=True),
    'vibes_ros/core/codecs/__init__.py': Target(('test/core/codecs/test_codec_registry.py',)),
    'vibes_ros/core/codecs/base.py': Target((
        'test/core/codecs/test_codec_base.py', 'test/core/codecs/test_codec_registry.py',
        'test/core/codecs/test_mono_codec.py', 'test/core/codecs/test_evt3_codec.py',
        'test/core/codecs/test_evt2_codec.py', 'test/core/codecs/test_libcaer_codecs.py',
        'test/core/codecs/test_aedat_file.py')),
    'vibes_ros/core/codecs/evt3.py': Target(CODEC_TESTS, jit=True),
    'vibes_ros/core/codecs/evt3_words.py': Target(CODEC_TESTS, jit=True, recompile=True),
    'vibes_ros/core/codecs/mono.py': Target(('test/core/codecs/test_mono_codec.py',
                                             'test/core/codecs/test_codec_registry.py')),
    'vibes_ros/core/codecs/evt2.py': Target(('test/core/codecs/test_evt2_codec.py',)),
    'vibes_ros/core/codecs/libcaer.py': Target(('test/core/codecs/test_libcaer_codecs.py',
                                                'test/core/codecs/test_codec_registry.py')),
    'vibes_ros/core/codecs/libcaer_cmp.py': Target(('test/core/codecs/test_libcaer_codecs.py',)),
    'vibes_ros/core/codecs/aedat_file.py': Target(('test/core/codecs/test_aedat_file.py',)),
    'vibes_ros/core/codecs/raw_file.py': Target(('test/core/codecs/test_raw_file.py',)),
    'vibes_ros/core/estimation/ekf.py': Target(('test/core/estimation/test_ekf.py',)),
    'vibes_ros/core/estimation/nufft_init.py': Target(
        ('test/core/estimation/test_nufft_steps.py', 'test/core/estimation/test_nufft_init.py')),
    'vibes_ros/core/estimation/refine.py': Target(('test/core/estimation/test_refine.py',),
                                                  jit=True),
    'vibes_ros/core/estimation/depth_map.py': Target(
        ('test/core/estimation/test_depth_tiles.py', 'test/core/estimation/test_depth_map.py'),
        jit=True),
    'vibes_ros/core/estimation/traces.py': Target(('test/core/estimation/test_traces.py',
                                                   'test/cli/test_fit.py')),
    'vibes_ros/core/estimation/layouts.py': Target(('test/core/estimation/test_layouts.py',)),
    'vibes_ros/core/estimation/depth.py': Target(
        ('test/core/estimation/test_depth_frequency.py',), jit=True),
    'vibes_ros/core/estimation/frequency.py': Target(
        ('test/core/estimation/test_depth_frequency.py',), jit=True),
    'vibes_ros/core/estimation/fusion.py': Target(('test/core/estimation/test_fusion.py',)),
    'vibes_ros/core/pipeline.py': Target(('test/core/test_pipeline.py',), jit=True),
    'vibes_ros/core/estimation/harmonics.py': Target(
        ('test/core/estimation/test_harmonic_model.py', 'test/core/estimation/test_ekf.py',
         'test/core/estimation/test_nufft_init.py')),
}
DEFAULT_PATHS = ('vibes_ros/core/tracking', 'vibes_ros/core/compensation.py',
                 'vibes_ros/core/codecs')

_PAIRS = ('Add_Sub', 'Sub_Add', 'Mul_Div', 'Div_Mul', 'FloorDiv_Div', 'Mod_FloorDiv', 'Pow_Mul',
          'LShift_RShift', 'RShift_LShift', 'BitAnd_BitOr', 'BitOr_BitAnd', 'BitXor_BitOr')
_COMPARISONS = ('Lt_LtE', 'LtE_Lt', 'Gt_GtE', 'GtE_Gt', 'Eq_NotEq', 'NotEq_Eq', 'Is_IsNot',
                'IsNot_Is', 'In_NotIn', 'NotIn_In')
OPERATORS = re.compile('core/(' + '|'.join(
    [f'ReplaceBinaryOperator_{pair}' for pair in _PAIRS]
    + [f'ReplaceComparisonOperator_{pair}' for pair in _COMPARISONS]
    + ['ReplaceUnaryOperator_Delete_(USub|Not|Invert)', 'AddNot', 'ReplaceTrueWithFalse',
       'ReplaceFalseWithTrue', 'ReplaceAndWithOr', 'ReplaceOrWithAnd',
       'ReplaceBreakWithContinue', 'ReplaceContinueWithBreak', 'ZeroIterationForLoop',
       'NumberReplacer', 'ExceptionReplacer']) + ')$')


@dataclasses.dataclass
class Outcome:
    """What became of one mutant."""

    operator: str
    occurrence: int
    line: int
    function: str
    before: str
    after: str
    killed: bool
    context: str = ''     # the source line above the mutated one
    reason: str = ''      # why it is equivalent, when listed so


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='scripts/mutate', description=__doc__.split('\n')[0])
    parser.add_argument('paths', nargs='*', help='modules or folders (default: tracking, '
                        'compensation, codecs)')
    parser.add_argument('--json', action='store_true', help='print the scores as JSON')
    parser.add_argument('--jobs', type=int, default=os.cpu_count() or 1,
                        help='mutants tested at once, each in its own copy of the tree')
    parser.add_argument('--max-mutants', type=int, default=0,
                        help='test only the first N mutants of each module (a quick look)')
    parser.add_argument('--survivors', action='store_true',
                        help="test again only the last run's survivors of each module (its "
                        'killed mutants count as killed while the module is unchanged)')
    return parser.parse_args(argv)


def modules_under(paths):
    """Return the TARGETS modules under the given files or folders, in TARGETS order."""
    chosen = []
    for path in paths:
        relative = pathlib.Path(path).resolve().relative_to(ROOT).as_posix()
        found = [module for module in TARGETS
                 if module == relative or module.startswith(relative.rstrip('/') + '/')]
        if not found:
            raise SystemExit(f'scripts/mutate: no module with covering tests under {path}; '
                             f'known: {", ".join(TARGETS)}')
        chosen.extend(module for module in found if module not in chosen)
    return chosen


def copy_tree(destination):
    """Copy the checkout's tracked and untracked, not ignored, files to ``destination``."""
    files = subprocess.run(['git', 'ls-files', '-z', '--cached', '--others',
                            '--exclude-standard'], cwd=ROOT, check=True,
                           capture_output=True).stdout.split(b'\0')
    for name in filter(None, (item.decode() for item in files)):
        source = ROOT / name
        if source.is_file():
            target = destination / name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target)


def test_command(tree, target):
    """Return the command line that runs ``target``'s tests on the copy ``tree``."""
    settings = [f'PYTHONPATH={tree}', f'NUMBA_CACHE_DIR={tree}/.numba',
                'ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST']
    if not target.jit:
        settings.append('NUMBA_DISABLE_JIT=1')
    command = shlex.join(['env', '-C', str(tree), *settings, sys.executable, '-m', 'pytest',
                          '-x', '-q', '-p', 'no:cacheprovider', *target.tests])
    if target.recompile:
        command = shlex.join(['sh', '-c', f'rm -rf {shlex.quote(f"{tree}/.numba")} && {command}'])
    return command


def check_baseline(trees, module, target):
    """Run the unmutated tests on every copy (warming its kernel cache); return the slowest."""
    slowest = 0.0
    for tree in trees:
        started = time.monotonic()
        result = subprocess.run(shlex.split(test_command(tree, target)), capture_output=True,
                                text=True)
        slowest = max(slowest, time.monotonic() - started)
        if result.returncode != 0:
            raise SystemExit(f'scripts/mutate: the tests of {module} fail unmutated:\n'
                             f'{result.stdout[-3000:]}')
    probe = subprocess.run(['env', '-C', str(trees[0]), f'PYTHONPATH={trees[0]}',
                            sys.executable, '-c', 'import vibes_ros; print(vibes_ros.__file__)'],
                           capture_output=True, text=True, check=True).stdout
    if not probe.startswith(str(trees[0])):
        raise SystemExit(f'scripts/mutate: the copy imports vibes_ros from {probe.strip()}')
    return slowest


def work_items(module, session):
    """Return cosmic-ray's work items for ``module`` (those of the chosen operators)."""
    from cosmic_ray.commands import init
    from cosmic_ray.work_db import WorkDB, use_db
    with use_db(str(session), WorkDB.Mode.create) as db:
        init([pathlib.Path(module)], db, {})
        items = list(db.pending_work_items)
    chosen = []
    for item in items:
        mutation = item.mutations[0]
        if not OPERATORS.match(mutation.operator_name):
            continue
        # NumberReplacer gives n + 1 then n - 1 for every number: one of them is enough
        if mutation.operator_name == 'core/NumberReplacer' and mutation.occurrence % 2:
            continue
        chosen.append(item)
    return sorted(chosen, key=lambda item: item.mutations[0].start_pos)


def changed_lines(diff):
    """Return (removed, added) source text of a unified diff, each stripped and joined."""
    removed, added = [], []
    for line in diff.splitlines():
        if line.startswith(('---', '+++', '@@')):
            continue
        if line.startswith('-'):
            removed.append(line[1:].strip())
        elif line.startswith('+'):
            added.append(line[1:].strip())
    return ' / '.join(removed), ' / '.join(added)


def load_equivalents():
    """Return {module: [entry]} from the checked-in list of equivalent mutants."""
    if not EQUIVALENT_FILE.exists():
        return {}
    return yaml.safe_load(EQUIVALENT_FILE.read_text()) or {}


def equivalence_reason(entries, outcome):
    """Return the listed reason if ``outcome`` is a listed equivalent mutant, else ''.

    An entry may also name the line above the mutated one (``context``) where the same change
    on the same text is equivalent in one place and not in another.
    """
    for entry in entries:
        if (entry['function'] == outcome.function and entry['before'] == outcome.before
                and entry['after'] == outcome.after
                and entry.get('context', outcome.context) == outcome.context):
            return entry['reason']
    return ''


def record_path(module):
    """Return the file that keeps a module's last outcomes."""
    return SESSIONS / (module.replace('/', '.') + '.json')


def source_digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def last_outcomes(module, tree):
    """Return the last run's outcomes of ``module`` if its source is unchanged since, else None."""
    path = record_path(module)
    if not path.exists():
        return None
    record = json.loads(path.read_text())
    if record['source_sha256'] != source_digest(tree / module):
        return None
    return [Outcome(**outcome) for outcome in record['outcomes']]


def run_module(module, target, trees, jobs, args, progress):
    """Mutate ``module`` on the copies; return its list of Outcome."""
    from cosmic_ray.mutating import mutate_and_test
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import MutationSpec, TestOutcome, WorkerOutcome
    SESSIONS.mkdir(parents=True, exist_ok=True)
    session = SESSIONS / (module.replace('/', '.') + '.sqlite')
    cwd = os.getcwd()
    os.chdir(trees[0])
    try:
        items = work_items(module, session)
    finally:
        os.chdir(cwd)
    if args.max_mutants:
        items = items[:args.max_mutants]
    outcomes = []
    previous = last_outcomes(module, trees[0]) if args.survivors else None
    if previous is not None:
        killed = {(o.operator, o.occurrence) for o in previous if o.killed}
        outcomes = [o for o in previous if o.killed]
        items = [item for item in items if (item.mutations[0].operator_name,
                                            item.mutations[0].occurrence) not in killed]
    timeout = 3.0 * check_baseline(trees, module, target) + 30.0
    free = queue.Queue()
    for tree in trees:
        free.put(tree)

    def run(item):
        tree = free.get()
        try:
            mutation = item.mutations[0]
            spec = MutationSpec(tree / module, mutation.operator_name, mutation.occurrence,
                                mutation.start_pos, mutation.end_pos)
            return mutate_and_test([spec], test_command(tree, target), timeout)
        finally:
            free.put(tree)

    # the copies hold the source as it was when the run began
    source_sha256 = source_digest(trees[0] / module)
    source = (trees[0] / module).read_text().splitlines()
    with use_db(str(session), WorkDB.Mode.open) as db, \
            concurrent.futures.ThreadPoolExecutor(jobs) as pool:
        futures = {pool.submit(run, item): item for item in items}
        for done, future in enumerate(concurrent.futures.as_completed(futures), 1):
            item = futures[future]
            result = future.result()
            db.set_result(item.job_id, result)
            progress(module, done, len(items))
            if result.worker_outcome == WorkerOutcome.NO_TEST:
                continue        # the operator found nothing to change there
            if result.worker_outcome != WorkerOutcome.NORMAL:
                raise SystemExit(f'scripts/mutate: {module}: {item.mutations[0]} failed: '
                                 f'{result.output}')
            mutation = item.mutations[0]
            line = mutation.start_pos[0]
            before, after = changed_lines(result.diff or '')
            outcome = Outcome(mutation.operator_name, mutation.occurrence, line,
                              mutation.definition_name or '<module>',
                              before or source[line - 1].strip(), after,
                              result.test_outcome != TestOutcome.SURVIVED,
                              source[line - 2].strip() if line > 1 else '')
            outcomes.append(outcome)
            if not outcome.killed:
                print(f'\n  alive {module}:{line} ({outcome.function}): {outcome.before}  ->  '
                      f'{outcome.after}', file=sys.stderr)
    outcomes.sort(key=lambda outcome: (outcome.line, outcome.operator, outcome.occurrence))
    if not args.max_mutants:
        record_path(module).write_text(json.dumps(
            {'source_sha256': source_sha256,
             'outcomes': [dataclasses.asdict(outcome) for outcome in outcomes]}, indent=1))
    return outcomes


def summary(outcomes):
    """Return the counts and score of one module's outcomes."""
    killed = sum(outcome.killed for outcome in outcomes)
    equivalent = sum(1 for outcome in outcomes if not outcome.killed and outcome.reason)
    survived = len(outcomes) - killed - equivalent
    score = killed / (killed + survived) if killed + survived else 1.0
    return {'killed': killed, 'survived': survived, 'equivalent': equivalent,
            'score': round(score, 4)}


def show_progress(module, done, total):
    print(f'\r[mutate] {module}: {done}/{total} tested', end='' if done < total else '\n',
          file=sys.stderr, flush=True)


def main(argv=None):
    # a SIGTERM unwinds like Ctrl-C, so the copies of the tree are removed
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    args = parse_args(argv)
    modules = modules_under(args.paths or DEFAULT_PATHS)
    equivalents = load_equivalents()
    jobs = max(args.jobs, 1)
    report = {}
    started = time.monotonic()
    with tempfile.TemporaryDirectory(prefix='vibes-mutate-') as scratch:
        trees = [pathlib.Path(scratch) / f'tree{index}' for index in range(jobs)]
        for tree in trees:
            copy_tree(tree)
        # the tests read the real recordings beside the project, so beside each copy too
        if SHARED.is_dir():
            (pathlib.Path(scratch) / 'shared').symlink_to(SHARED)
        for module in modules:
            module_started = time.monotonic()
            outcomes = run_module(module, TARGETS[module], trees, jobs, args, show_progress)
            listed = equivalents.get(module, [])
            for outcome in outcomes:
                if not outcome.killed:
                    outcome.reason = equivalence_reason(listed, outcome)
            report[module] = summary(outcomes)
            print(f'[mutate] {module}: {report[module]} in '
                  f'{time.monotonic() - module_started:.0f} s', file=sys.stderr)
            for outcome in outcomes:
                if not outcome.killed and not outcome.reason:
                    print(f'  survived {module}:{outcome.line} ({outcome.function}): '
                          f'{outcome.before}  ->  {outcome.after}', file=sys.stderr)
            stale = [entry for entry in listed
                     if not any(equivalence_reason([entry], outcome) for outcome in outcomes)]
            for entry in stale if not args.max_mutants else ():
                print(f'  listed as equivalent but not generated (stale?): {module} '
                      f'({entry["function"]}): {entry["before"]}', file=sys.stderr)
    print(f'[mutate] {len(modules)} modules in {time.monotonic() - started:.0f} s with '
          f'{jobs} jobs', file=sys.stderr)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        for module, counts in report.items():
            print(f'{module}: {counts["score"]:.1%} killed ({counts["killed"]} killed, '
                  f'{counts["survived"]} survived, {counts["equivalent"]} equivalent)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
