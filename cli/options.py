"""Every click option, declared once (rasterio's options.py style).

Defaults are the library's own (:data:`keybake.RESAMPLE_DEFAULTS`,
:data:`keybake.compare.DIFF_DEFAULTS`), shown by ``--help``.  Format choices
and the reader/writer flags of each format are read from the format registry
(:data:`keybake.formats.FORMATS`) when a command parses its arguments, so the
command line knows no format by name and a format registered at run time
brings its own flags.
"""
from __future__ import annotations

import click

from keybake.compare import DIFF_DEFAULTS
from keybake.formats import FORMATS, STDIO_FORMAT
from keybake.methods import METHODS
from keybake.resample import RESAMPLE_DEFAULTS
from keybake.sampling import EXTRAPOLATIONS

__all__ = ["RegistryChoice", "FormatCommand", "format_params", "common_options", "input_options",
           "output_options", "sampling_options", "diff_options", "method_option", "MethodType",
           "global_options", "report_option", "dry_run_option", "batch_options"]


def _compose(*decorators):
    def apply(f):
        for d in reversed(decorators):
            f = d(f)
        return f

    return apply


class RegistryChoice(click.Choice):
    """A choice among the keys of a live registry, read when a value is parsed (not at import)."""

    def __init__(self, keys):
        self._keys = keys
        super().__init__(())

    @property
    def choices(self):
        return tuple(self._keys())

    @choices.setter
    def choices(self, _value):  # click.Choice.__init__ assigns it; the registry decides
        pass


def _float_list(ctx, param, value):
    if value is None:
        return None
    try:
        return [float(x) for x in value.split(",") if x.strip()]
    except ValueError:
        raise click.BadParameter(f"expected comma-separated numbers, got {value!r}") from None


# -- format options: built from the registry ------------------------------------------

_CACHE: dict = {}


def _click_option(role: str, declared: list) -> click.Option:
    """One flag for an option name that one or more formats declare (``declared``: [(Format, Option)])."""
    first = declared[0][1]
    choices = [c for _, o in declared for c in (o.choices or ())]
    defaults = {o.default for _, o in declared}
    flag = first.type is bool and not choices  # a bool option is a flag: --sparse, not --sparse true
    option = click.Option(
        ["--" + first.name.replace("_", "-"), first.name],
        type=None if flag else click.Choice(list(dict.fromkeys(choices))) if choices else first.type,
        is_flag=flag,
        default=first.default if len(defaults) == 1 else None, show_default=len(defaults) == 1,
        help=first.help,
    )
    option.keybake_section = f"{' / '.join(f.title for f, _ in declared)} {role} options"
    return option


def format_params(role: str) -> list:
    """click options for every reader (``role="input"``) or writer (``"output"``) option of every format."""
    by_name: dict = {}
    for fmt in FORMATS.values():
        for option in fmt.options(role):
            by_name.setdefault(option.name, []).append((fmt, option))
    params = []
    for name, declared in by_name.items():
        key = (role, name, tuple((f.name, o) for f, o in declared))
        if key not in _CACHE:
            _CACHE[key] = _click_option(role, declared)
        params.append(_CACHE[key])
    return params


class FormatCommand(click.Command):
    """A command that also takes the reader and/or writer options of every registered format.

    ``roles`` is ``("input",)`` for commands that only read, ``("input",
    "output")`` for those that also write.  The flags are added when the
    command parses or prints help, and ``--help`` lists them in one section
    per format.
    """

    def __init__(self, *args, roles=("input",), **kwargs):
        super().__init__(*args, **kwargs)
        self.roles = tuple(roles)

    def format_option_params(self, ctx, role: str) -> list:
        """The flags of ``role``'s format options (a command's own option of the same name or flag wins)."""
        if role not in self.roles:
            return []
        names = {p.name for p in self.params}
        flags = {o for p in self.params for o in p.opts}
        return [p for p in format_params(role) if p.name not in names and not flags.intersection(p.opts)]

    def get_params(self, ctx):
        params = super().get_params(ctx)
        extra = [p for role in self.roles for p in self.format_option_params(ctx, role)]
        help_option = self.get_help_option(ctx)
        if help_option is not None and params and params[-1] is help_option:
            return params[:-1] + extra + [help_option]
        return params + extra

    def format_options(self, ctx, formatter):
        sections: dict = {}
        general = []
        for param in self.get_params(ctx):
            record = param.get_help_record(ctx)
            if record is not None:
                section = getattr(param, "keybake_section", None)
                (sections.setdefault(section, []) if section else general).append(record)
        if general:
            with formatter.section("Options"):
                formatter.write_dl(general)
        for title, records in sections.items():
            with formatter.section(title):  # the format's own spelling ("glTF")
                formatter.write_dl(records)


# -- options shared by commands -----------------------------------------------------

class MethodType(click.ParamType):
    """A method name, checked against the live ``keybake.methods.METHODS`` when parsed (run-time registrations count)."""

    name = "method"

    def convert(self, value, param, ctx):
        if value not in METHODS:
            self.fail(f"expected one of {', '.join(METHODS)}, got {value!r}", param, ctx)
        return value

    def get_metavar(self, param, ctx=None):
        return "[" + "|".join(METHODS) + "]"


class _MethodOption(click.Option):
    """An option whose help lists the methods registered when the help is shown."""

    def get_help_record(self, ctx):
        listing = "; ".join(f"{m.name}: {m.summary}" for m in METHODS.values())
        self.help = f"{self.lead} ({listing})."
        return super().get_help_record(ctx)


def method_option(lead: str, default: str):
    """The shared ``--method`` option; ``lead`` starts its help, ``default`` is the library's."""
    def apply(f):
        f = click.option("--method", cls=_MethodOption, type=MethodType(), default=default, show_default=True)(f)
        next(p for p in f.__click_params__ if p.name == "method").lead = lead
        return f

    return apply


def _or_global(ctx, param, value):
    """A flag given before the subcommand (``keybake -q resample …``) counts as given after it."""
    root = ctx.find_root()
    return bool(value) or (root is not ctx and bool(root.params.get(param.name)))


#: -q/--debug/--strict: the group takes them too (cli/main.py), with the same names and help.
GLOBAL_FLAGS = (
    (("-q", "--quiet"), "Print no warnings, progress or summary."),
    (("--debug",), "Show tracebacks on errors."),
    (("--strict",), "Treat warnings as errors (exit 2, nothing written)."),
)

common_options = _compose(*(click.option(*flags, is_flag=True, callback=_or_global, help=text)
                            for flags, text in GLOBAL_FLAGS))

global_options = _compose(*(click.option(*flags, is_flag=True, help=text[:-1] + "; also after the command.")
                            for flags, text in GLOBAL_FLAGS))

report_option = click.option(
    "--report", metavar="FILE|-",
    help="Write a JSON report (inputs, outputs, tracks, samples, keys in/out, warnings, timings) to FILE, '-' for stdout.")

dry_run_option = click.option(
    "--dry-run", is_flag=True,
    help="Do everything but write: the bake runs, nothing is written; --report says what would be.")

input_options = _compose(
    click.option("--input-format", type=RegistryChoice(lambda: FORMATS),
                 help=f"Input format (default: by extension; stdin: {STDIO_FORMAT})."),
    click.option("--select", "--mask", "select", multiple=True, metavar="PATTERN",
                 help="Only tracks matching PATTERN (repeatable): a glob on the prim path, PATH[JOINT] for a "
                      "SkelAnimation joint, PATH/** for a prim and its descendants. --mask as in usdcat."),
)

def output_format_names() -> list:
    """What --output-format takes: the extensions formats write (``usdc``) not named like a format, then every format."""
    exts = [e.lstrip(".") for f in FORMATS.values() for e in f.write_extensions]
    return [e for e in dict.fromkeys(exts) if e not in FORMATS] + list(FORMATS)


#: ``--flatten``: the alias of a writer option value (usdcat's flag), for the formats that declare that value.
FLATTEN = ("usd_layout", "flatten")

output_options = _compose(
    click.option("-o", "--output", metavar="FILE", help="Output file ('-' for stdout)."),
    click.option("--flatten", is_flag=True, help="Same as --usd-layout flatten (usdcat's --flatten)."),
    click.option("--output-format", type=RegistryChoice(output_format_names),
                 help=f"Output format, or an extension it writes (usdc): a batch names its outputs with it "
                      f"(default: by extension; stdout: {STDIO_FORMAT})."),
)

_R = RESAMPLE_DEFAULTS



def _fidelity_tol(ctx, param, value):
    if value is None or isinstance(value, tuple):
        return value
    from keybake.errors import KeybakeError
    from keybake.fidelity import parse_fidelity_tol

    try:
        return parse_fidelity_tol(value)
    except KeybakeError as e:
        raise click.BadParameter(e.what) from None


sampling_options = _compose(
    click.option("--fps", type=float, default=_R["fps"],
                 help="Samples per second (default: the source's framesPerSecond); also the output's framesPerSecond."),
    click.option("--step", "--sample-by", type=float, default=_R["step"],
                 help="Time codes between samples (instead of --fps); --sample-by as in Maya's bakeResults."),
    click.option("--times", callback=_float_list, default=_R["times"], metavar="LIST",
                 help="Explicit comma-separated sample times."),
    click.option("--start", type=float, default=_R["start"], help="First sample time (default: source start, else first key)."),
    click.option("--end", type=float, default=_R["end"],
                 help="Last sample time (default: source end, else last key); always sampled, even off the grid."),
    method_option("Interpolation", _R["method"]),
    click.option("--keep-keys", is_flag=True, default=_R["keep_keys"], help="Also sample at every original key time in range."),
    click.option("--extrapolate", type=click.Choice(list(EXTRAPOLATIONS)), default=_R["extrapolate"], show_default=True,
                 help="Outside a track's keys."),
    click.option("--max-samples", type=int, default=_R["max_samples"], show_default=True,
                 help="Refuse when samples x tracks exceeds this."),
    click.option("--fidelity-tol", callback=_fidelity_tol, metavar="DEG,UNITS",
                 default=",".join(map(repr, _R["fidelity_tol"])), show_default=True,
                 help="Warn for each track whose bake departs from the source's own interpolation (checked "
                      "between keys) by more than DEG degrees or UNITS scene units."),
    click.option("--allow-empty", is_flag=True, default=_R["allow_empty"],
                 help="Bake an input without animated tracks (else an error)."),
)

_D = DIFF_DEFAULTS

diff_options = _compose(
    method_option("How A and B are evaluated between their keys", _D["method"]),
    click.option("--rot-tol", type=float, default=_D["rot_tol"], show_default=True, help="Degrees."),
    click.option("--pos-tol", type=float, default=_D["pos_tol"], show_default=True, help="Scene units."),
    click.option("--scale-tol", type=float, default=_D["scale_tol"], show_default=True, help="Absolute."),
    click.option("--shell", type=float, default=_D["shell"], metavar="R",
                 help="Also measure displacement of virtual vertices at distance R."),
    click.option("--mesh", "mesh", type=str, metavar="FILE", help="Also measure displacement of this mesh's vertices."),
    click.option("--dist-tol", type=float, default=_D["dist_tol"], show_default=True, help="Tolerance for --shell/--mesh."),
)

json_option = click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")

batch_options = _compose(
    click.option("--out-dir", type=click.Path(file_okay=False),
                 help="Bake every input into this folder (created if missing), keeping base names; see docs/batch.md."),
    click.option("--parents", is_flag=True, help="Create missing parent folders of -o FILE."),
    click.option("-j", "--jobs", type=click.IntRange(min=0), default=1, show_default=True,
                 help="Files baked in parallel processes (0: one per core)."),
    click.option("--fail-fast", is_flag=True, help="Stop at the first failing file (nothing is written either way)."),
)
