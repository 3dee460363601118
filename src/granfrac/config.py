"""The run configuration (DESIGN §2, docs/config.md): pydantic models, YAML loading, overrides.

A config is validated whole before any work starts. Every refusal is a ``ConfigError`` of one
line, ``<source>: <key.path> = <value>: expected <what is allowed>``, where the source is the
file or, for a value given on the command line, the ``--set`` override. Unknown keys are refused
with the nearest valid key suggested.

YAML is read with two differences from PyYAML's safe loader: ``1e-3`` is a number (as in
YAML 1.2; PyYAML would read a string), and a key repeated in one mapping is an error.
"""

from __future__ import annotations

import difflib
import re
import types
from pathlib import Path
from typing import Any, Literal, Union, get_args, get_origin

import annotated_types
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from granfrac.errors import ConfigError

# ---------------------------------------------------------------------------------------------
# The schema


class _Section(BaseModel):
    """A group of keys: unknown keys refused, no silent type coercion, no inf or nan."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


class Particles(_Section):
    n: int = Field(5000, ge=1)
    shape: Literal["pentagon", "polygon", "disc", "irregular", "voronoi"] = "pentagon"
    n_vertices: int = Field(5, ge=3, le=32)
    size_ratio: float = Field(0.5, ge=0, lt=1)
    orientation: float | Literal["random"] = 0.0
    density: float = Field(1.0, gt=0)
    # irregular: random convex polygons inscribed in the deposited discs (geometry.shapes).
    n_vertices_min: int = Field(5, ge=3, le=32)
    n_vertices_max: int = Field(8, ge=3, le=32, description=(
        "an integer, n_vertices_min <= n_vertices_max <= 32"))
    elongation_min: float = Field(1.0, ge=1)
    elongation_max: float = Field(1.5, ge=1, description=(
        "a number, 1 <= elongation_min <= elongation_max"))
    angularity: float = Field(0.5, ge=0, lt=1)
    # voronoi: cells of a seeded tessellation of the box, offset inwards (geometry.shapes).
    voronoi_gap: float | None = Field(None, ge=0, lt=0.5)
    voronoi_lloyd: int = Field(2, ge=0, le=50)

    @field_validator("n_vertices_max", "elongation_max")
    @classmethod
    def _range(cls, value, info):
        """A range's upper end below its lower end (``x_max < x_min``) is refused."""
        lower = info.data.get(info.field_name.replace("_max", "_min"))
        if lower is not None and value < lower:
            raise ValueError(f"{info.field_name} < {info.field_name.replace('_max', '_min')}")
        return value


_FILE_RULE = "a path to a .wkt, .geojson/.json or .csv file (required when source = 'file')"
_SOURCE_RULE = ("one of 'generate', 'file', 'lattice'; a lattice holds equal pentagons, "
                "polygons or discs (particles.shape), not 'irregular' or 'voronoi'")


class Packing(_Section):
    """Where the grains come from: the pack pipeline, a file of polygons, or a lattice."""

    source: Literal["generate", "file", "lattice"] = Field("generate", description=_SOURCE_RULE)
    file: str | None = Field(None, description=_FILE_RULE, validate_default=True)
    length_unit: str = "1"
    convex_hull: bool = False
    overlap_tolerance: float = Field(1e-3, ge=0, lt=1)
    gap: float = Field(0.0, ge=0, lt=1)

    @field_validator("file")
    @classmethod
    def _file_given(cls, value: str | None, info) -> str | None:
        if info.data.get("source") == "file" and not value:
            raise ValueError(_FILE_RULE)
        if value is not None and not value.lower().endswith(FILE_SUFFIXES):
            raise ValueError(_FILE_RULE)
        return value


# The packing file formats, by suffix (io.polygons).
FILE_SUFFIXES = (".wkt", ".geojson", ".json", ".csv")


class Box(_Section):
    aspect_ratio: float = Field(1.2, gt=0)


class Deposit(_Section):
    initial_solid_fraction: float = Field(0.6, gt=0, le=0.6)
    gravity: float = Field(1e-2, gt=0)
    max_steps: int = Field(20000, ge=1)


class Compaction(_Section):
    target_solid_fraction: float = Field(0.84, gt=0, lt=1)
    wall_velocity: float = Field(5e-3, gt=0)
    mix_every: int = Field(500, ge=0)
    mix_dphi: float = Field(0.005, ge=0, lt=1)
    mix_steps: int = Field(100, ge=1)
    mix_velocity: float = Field(0.05, ge=0)
    mu: float = Field(0.0, ge=0)
    rotation: Literal["free", "locked"] = "free"
    max_steps: int = Field(200000, ge=1)


class Smoothing(_Section):
    depth: float = Field(0.1, ge=0)
    min_coverage: float = Field(0.15, ge=0, lt=1)
    min_area_fraction: float = Field(0.5, gt=0, le=1)


# contact.refresh_distance at most this share of contact.alert: a pair that the last narrow
# phase left out is then still at least alert / 2 apart (contact.persist).
MAX_REFRESH_SHARE = 0.25


class Contact(_Section):
    mu_pp: float = Field(0.3, ge=0)
    mu_pw: float = Field(0.5, ge=0)
    alert: float = Field(0.05, gt=0)
    margin: float = Field(0.25, gt=0)
    refresh_distance: float = Field(1e-4, ge=0)

    @model_validator(mode="after")
    def _refresh_within_alert(self) -> "Contact":
        if self.refresh_distance > MAX_REFRESH_SHARE * self.alert:
            raise ValueError(f"refresh_distance = {self.refresh_distance:g} must be at most "
                             f"alert / {1 / MAX_REFRESH_SHARE:g} = "
                             f"{MAX_REFRESH_SHARE * self.alert:g} (0 runs the "
                             "narrow phase every step)")
        return self


class Cohesion(_Section):
    E: float = Field(1.0, gt=0)
    nu: float = Field(0.25, gt=-1, lt=0.5)
    sigma_r: float = Field(5e-3, gt=0)
    R_over_r: float = Field(1.0, gt=0)
    z_target: float | None = Field(None, gt=0)
    damping_ratio: float = Field(1.0, ge=0)
    integration: Literal["implicit", "explicit"] = "implicit"
    hull_edge_factor: float = Field(1.5, gt=1)


class Loading(_Section):
    velocity: float = Field(2e-5, gt=0)
    max_strain: float = Field(0.05, gt=0)
    stop_drop: float = Field(0.5, gt=0, lt=1)
    record_every: int = Field(100, ge=1)
    snapshot_every: int = Field(10000, ge=1)
    checkpoint_every: int = Field(20000, ge=1)
    checkpoint_minutes: float = Field(5.0, gt=0)


class LabTest(_Section):
    """Which laboratory test the load stage runs (docs/model.md, "The laboratory tests").

    ``confining_stress`` (σ3, in units of E) belongs to the biaxial test, which needs it;
    ``diameter`` (D, in d) to the Brazilian one, null for the largest disc the sample holds
    with a margin of one grain (stages.labtests.brazilian).
    """

    kind: Literal["uniaxial", "brazilian", "biaxial"] = "uniaxial"
    confining_stress: float | None = Field(None, gt=0)
    diameter: float | None = Field(None, gt=0)

    @model_validator(mode="after")
    def _keys_of_the_kind(self) -> "LabTest":
        if self.confining_stress is not None and self.kind != "biaxial":
            raise ValueError(f"test.confining_stress = {self.confining_stress!r}: a confining "
                             f"stress belongs to test.kind = 'biaxial', not {self.kind!r} (set "
                             f"test.kind: biaxial, or leave test.confining_stress out)")
        if self.confining_stress is None and self.kind == "biaxial":
            raise ValueError("test.kind = 'biaxial' needs test.confining_stress (σ3 / E, a "
                             "number > 0)")
        if self.diameter is not None and self.kind != "brazilian":
            raise ValueError(f"test.diameter = {self.diameter!r}: a diameter belongs to "
                             f"test.kind = 'brazilian', not {self.kind!r}")
        return self


class Time(_Section):
    dt: float = Field(0.1, gt=0)


class Solver(_Section):
    tol: float = Field(1e-4, gt=0)
    criterion: Literal["impulse", "velocity"] = "impulse"
    max_iter: int = Field(1000, ge=1)
    theta: float = Field(0.5, ge=0.5, le=1)
    local_level: float = Field(3.0, ge=0)


class Guards(_Section):
    max_overlap: float = Field(0.1, gt=0)
    max_kinetic_energy: float = Field(1.0, gt=0)
    max_nonconverged_share: float = Field(0.05, ge=0, le=1)


_NAME_RULE = "a non-empty string without '/' or '\\' (it names the run folder)"


class Config(_Section):
    """The whole configuration of a run; every key has a default except that ``name`` is filled
    from the file's stem by ``load_config``."""

    name: str | None = Field(None, description=_NAME_RULE)
    seed: int = Field(12345, ge=0)
    particles: Particles = Field(default_factory=Particles)
    packing: Packing = Field(default_factory=Packing)
    box: Box = Field(default_factory=Box)
    deposit: Deposit = Field(default_factory=Deposit)
    compaction: Compaction = Field(default_factory=Compaction)
    smoothing: Smoothing = Field(default_factory=Smoothing)
    contact: Contact = Field(default_factory=Contact)
    cohesion: Cohesion = Field(default_factory=Cohesion)
    loading: Loading = Field(default_factory=Loading)
    test: LabTest = Field(default_factory=LabTest)
    time: Time = Field(default_factory=Time)
    solver: Solver = Field(default_factory=Solver)
    guards: Guards = Field(default_factory=Guards)

    @model_validator(mode="before")
    @classmethod
    def _empty_sections_take_defaults(cls, data: Any) -> Any:
        # ``cohesion:`` with nothing under it reads as null: it means "all defaults".
        if isinstance(data, dict):
            groups = _section_models(cls)
            return {k: {} if v is None and k in groups else v for k, v in data.items()}
        return data

    @field_validator("name")
    @classmethod
    def _name_is_a_folder_name(cls, name: str | None) -> str | None:
        if name is not None and (not name or name in (".", "..") or re.search(r"[/\\\0]", name)):
            raise ValueError(_NAME_RULE)
        return name

    @model_validator(mode="after")
    def _lattice_shapes(self) -> "Config":
        if (self.packing.source == "lattice"
                and self.particles.shape in ("irregular", "voronoi")):
            raise ValueError(f"packing.source = 'lattice', particles.shape = "
                             f"{self.particles.shape!r}: expected {_SOURCE_RULE}")
        return self

    def to_yaml(self) -> str:
        """The resolved config as YAML text: every key, defaults filled, in schema order."""
        return yaml.safe_dump(self.model_dump(), sort_keys=False, default_flow_style=False)


# ---------------------------------------------------------------------------------------------
# Loading


def load_config(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> Config:
    """Read a YAML config file, apply ``--set key.path=value`` overrides, validate the whole.

    The values of overrides are YAML scalars (``0.01``, ``1e-3``, ``null``, ``random``). A
    missing ``name`` is the file's stem; a relative ``packing.file`` from the file is taken
    from the file's folder. Raises ``ConfigError`` with one line.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such config file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"{path}: cannot read the config file ({err})") from None
    data = _parse_mapping(text, str(path))
    sources = _apply_overrides(data, overrides, str(path))
    if data.get("name") is None:
        data["name"] = path.stem
    config = _validate(data, str(path), sources)
    packing_file = config.packing.file
    if (packing_file and "packing.file" not in sources
            and not Path(packing_file).is_absolute()):
        # A packing file named in a config is found beside it (one given by --set, from here).
        packing = config.packing.model_copy(update={"file": str(path.parent / packing_file)})
        config = config.model_copy(update={"packing": packing})
    return config


def config_from_yaml_text(text: str, source: str = "stored config") -> Config:
    """Validate a config held as YAML text, e.g. the resolved config stored in an HDF5 file."""
    return _validate(_parse_mapping(text, source), source, {})


# The top-level keys that each stage reads, in the order of the pipeline (DESIGN §6). The pack
# stage's engine reads contact, time, solver and guards too, as the load stage's does; the
# seed, which every stage draws from, is the packing's.
STAGE_KEYS = {
    "pack": ("seed", "particles", "packing", "box", "deposit", "compaction", "smoothing",
             "contact", "time", "solver", "guards"),
    "bond": ("cohesion",),
    "load": ("loading", "test", "solver", "time", "contact", "guards"),
}


def branch_keys(stage: str) -> tuple[str, ...]:
    """The top-level keys that ``stage``, run again from a run's files, lets ``--set`` change:
    those it and the later stages read (the earlier stages' files fix the others)."""
    stages = list(STAGE_KEYS)
    later = stages[stages.index(stage):]
    return tuple(dict.fromkeys(key for name in later for key in STAGE_KEYS[name]))


def apply_overrides(config: Config, overrides: list[str] | tuple[str, ...], stage: str,
                    source: str = "stored config") -> Config:
    """``config`` (a resolved config, e.g. one stored in a run's file) with ``--set`` overrides
    applied and the whole validated again, as ``load_config`` does.

    Only the keys of ``branch_keys(stage)`` may be changed: any other key of the schema is
    refused with a ConfigError naming it, its value and the keys the stage accepts; an unknown
    key is refused as in a file. ``source`` names where ``config`` comes from in messages.
    """
    data = config.model_dump()
    return _validate(data, source, _apply_overrides(data, overrides, source, stage))


def differences(old: Config, new: Config) -> dict[str, tuple[Any, Any]]:
    """The dotted keys whose values differ between two configs: ``{key: (old, new)}``, in
    schema order."""
    return _differences(old.model_dump(), new.model_dump(), "")


def _differences(old: dict, new: dict, prefix: str) -> dict[str, tuple[Any, Any]]:
    changed = {}
    for name, value in new.items():
        if isinstance(value, dict):
            changed.update(_differences(old[name], value, f"{prefix}{name}."))
        elif old[name] != value:
            changed[f"{prefix}{name}"] = (old[name], value)
    return changed


def _apply_overrides(data: dict, overrides: list[str] | tuple[str, ...], source: str,
                     stage: str | None = None) -> dict[str, str]:
    """Assign each ``--set key.path=value`` in ``data``, only keys of ``branch_keys(stage)``
    if a stage is given; return, for the error messages, the override that set each key."""
    sources = {}
    for override in overrides:
        key, value = _parse_override(override)
        if stage is not None:
            _check_branch_key(key, value, override, stage)
        _assign(data, key, value, override, source)
        sources[key] = f"--set {override}"
    return sources


def _check_branch_key(key: str, value: Any, override: str, stage: str) -> None:
    """ConfigError if ``key`` is a key of the schema that ``stage`` does not accept; unknown
    keys are left to the validation, which suggests the nearest one."""
    accepted = branch_keys(stage)
    section = key.split(".")[0]
    if section in Config.model_fields and section not in accepted:
        allowed = ", ".join(f"{name}.*" for name in accepted)
        raise ConfigError(f"--set {override}: {key} = {value!r}: the {stage} stage accepts only "
                          f"{allowed} (the keys it and the later stages read)")


def _parse_mapping(text: str, source: str) -> dict:
    try:
        data = yaml.load(text, Loader=_Loader)
    except yaml.YAMLError as err:
        raise ConfigError(f"{source}: not valid YAML: {_yaml_problem(err)}") from None
    if not isinstance(data, dict):
        found = "nothing" if data is None else f"a {type(data).__name__}"
        raise ConfigError(f"{source}: expected a mapping of keys at the top level, found {found}")
    return data


def _parse_override(override: str) -> tuple[str, Any]:
    key, sep, raw = override.partition("=")
    key = key.strip()
    if not sep or not re.fullmatch(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*)*", key):
        raise ConfigError(f"--set {override}: expected KEY.PATH=VALUE, e.g. cohesion.sigma_r=0.01")
    try:
        value = yaml.load(raw, Loader=_Loader)
    except yaml.YAMLError as err:
        raise ConfigError(f"--set {override}: the value is not valid YAML: "
                          f"{_yaml_problem(err)}") from None
    if isinstance(value, (dict, list)):
        raise ConfigError(f"--set {override}: the value must be a single number, word or null")
    return key, value


def _assign(data: dict, key: str, value: Any, override: str, source: str) -> None:
    """Set ``data[a][b][c] = value`` for ``key = "a.b.c"``, creating the groups on the way."""
    *groups, leaf = key.split(".")
    node, model = data, Config
    for depth, part in enumerate(groups):
        where = ".".join(groups[: depth + 1])
        field = model.model_fields.get(part) if model is not None else None
        if field is not None and not _is_model(field.annotation):
            raise ConfigError(f"--set {override}: {where} is a value, not a group of keys")
        model = field.annotation if field is not None else None
        if node.get(part) is None:
            node[part] = {}
        node = node[part]
        if not isinstance(node, dict):
            raise ConfigError(f"{source}: {where} = {node!r}: expected a group of keys")
    node[leaf] = value


def _validate(data: dict, source: str, sources: dict[str, str]) -> Config:
    try:
        return Config.model_validate(data)
    except ValidationError as err:
        raise ConfigError(_describe(err, source, sources)) from None


# ---------------------------------------------------------------------------------------------
# Error messages


def _describe(err: ValidationError, source: str, sources: dict[str, str]) -> str:
    """One line for the first problem of ``err``, and how many more there are."""
    lines: dict[str, str] = {}
    for problem in err.errors():
        key, line = _problem_line(problem)
        if key not in lines:
            origin = next((s for k, s in sources.items() if _overlap(k, key)), source)
            lines[key] = f"{origin}: {line}"
    first, *rest = lines.values()
    if rest:
        first += f" (and {len(rest)} more problem{'s' if len(rest) > 1 else ''})"
    return first


def _problem_line(problem: dict) -> tuple[str, str]:
    """The dotted key of a pydantic problem, and its message without the source."""
    loc = [str(part) for part in problem["loc"]]
    if not loc:  # a rule across sections (Config's model validators)
        return "", problem["msg"].removeprefix("Value error, ")
    models: list[type[BaseModel] | None] = [Config]  # models[k]: the group holding loc[k]
    path: list[str] = []
    for part in loc:
        group = models[-1]
        if group is None or part not in group.model_fields:
            break
        path.append(part)
        annotation = group.model_fields[part].annotation
        models.append(annotation if _is_model(annotation) else None)
    if problem["type"] in ("extra_forbidden", "invalid_key"):
        key = ".".join(loc)
        group = models[len(path)] or Config
        return key, f"{key}: unknown key{_suggestion(group, path, loc[len(path)])}"
    key = ".".join(path)
    if problem["type"] == "value_error" and models[len(path)] is not None:
        # A group's own check across its keys: its message names them.
        return key, problem["msg"].removeprefix("Value error, ")
    field = models[len(path) - 1].model_fields[path[-1]]
    return key, f"{key} = {problem['input']!r}: expected {_allowed(path[-1], field)}"


def _overlap(a: str, b: str) -> bool:
    """True if one dotted key path is the other or lies inside it."""
    return a == b or a.startswith(b + ".") or b.startswith(a + ".")


def _suggestion(parent: type[BaseModel], path: list[str], leaf: str) -> str:
    """`` (did you mean x.y?)`` for the nearest key among siblings, else anywhere in the schema."""
    prefix = "".join(f"{p}." for p in path)
    siblings = {name.lower(): f"{prefix}{name}" for name in parent.model_fields}
    everywhere = {name.lower(): f"{section}.{name}"
                  for section, model in _section_models(Config).items()
                  for name in model.model_fields}
    for candidates in (siblings, everywhere):
        match = difflib.get_close_matches(leaf.lower(), candidates, n=1, cutoff=0.6)
        if match:
            return f" (did you mean {candidates[match[0]]}?)"
    return ""


def _allowed(name: str, field) -> str:
    """What a field accepts, in words: ``a number, -1 < nu < 0.5``."""
    if field.description:
        return field.description
    if _is_model(field.annotation):
        return f"a group of {name} keys ({', '.join(field.annotation.model_fields)})"
    members = get_args(field.annotation) if _is_union(field.annotation) else (field.annotation,)
    kinds = " or ".join(_kind(member) for member in members)
    bounds = _bounds(name, field.metadata)
    return f"{kinds}, {bounds}" if bounds else kinds


def _kind(annotation: Any) -> str:
    if get_origin(annotation) is Literal:
        values = ", ".join(repr(v) for v in get_args(annotation))
        return f"one of {values}" if len(get_args(annotation)) > 1 else values
    return {int: "an integer", float: "a number", str: "a string", type(None): "null"}[annotation]


def _bounds(name: str, metadata: list) -> str:
    lower = upper = None
    for item in metadata:
        if isinstance(item, annotated_types.Gt):
            lower = ("<", item.gt)
        elif isinstance(item, annotated_types.Ge):
            lower = ("<=", item.ge)
        elif isinstance(item, annotated_types.Lt):
            upper = ("<", item.lt)
        elif isinstance(item, annotated_types.Le):
            upper = ("<=", item.le)
    if lower and upper:
        return f"{lower[1]} {lower[0]} {name} {upper[0]} {upper[1]}"
    if lower:
        return f"{name} {lower[0].replace('<', '>')} {lower[1]}"
    if upper:
        return f"{name} {upper[0]} {upper[1]}"
    return ""


def _is_model(annotation: Any) -> bool:
    return isinstance(annotation, type) and issubclass(annotation, BaseModel)


def _is_union(annotation: Any) -> bool:
    return get_origin(annotation) in (Union, types.UnionType)


def _section_models(model: type[BaseModel]) -> dict[str, type[BaseModel]]:
    return {name: f.annotation for name, f in model.model_fields.items() if _is_model(f.annotation)}


# ---------------------------------------------------------------------------------------------
# YAML


class _Loader(yaml.SafeLoader):
    """Safe loader that reads ``1e-3`` as a float and refuses a key repeated in one mapping."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            if isinstance(key, (str, int, float, bool)) and key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"the key {key!r} is given twice", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def _yaml_problem(err: yaml.YAMLError) -> str:
    """The short cause and place of a YAML error, on one line."""
    mark = getattr(err, "problem_mark", None)
    problem = getattr(err, "problem", None) or str(err)
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
    return where + " ".join(problem.split())
