"""A bridge file: an engineer's own bridge data in TOML, checked against the
FMU's own model description before anything is simulated or written.

The keys are the FMU's parameter names; the dotted ones are tables:

    J1 = 0.21
    drive = "squirrelCage"      # or 2
    [motor]
    Mst = 14.0

Names, types, units and defaults come from the FMU (fmpy's
read_model_description), never from a list kept here. Whatever the file
gets wrong is one `BridgeFileError` with one line for the user.
"""

import difflib
import math
import os
import tomllib

# Chosen by the job itself for each of its runs, so a file cannot set them.
SET_BY_THE_JOB = {
    "loadCase": "the job runs every load case",
}


class BridgeFileError(Exception):
    """Bad input: the message is the one line the user sees."""


def flatten(table, prefix=""):
    """{'motor': {'Mst': 14}} -> {'motor.Mst': 14}, in the file's order."""
    flat = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


def parameters(md):
    """The FMU's tunable inputs of a run: its parameters, by name."""
    return {v.name: v for v in md.modelVariables if v.causality == "parameter"}


def unit(v):
    return v.unit or (v.declaredType.unit if v.declaredType is not None else None) or ""


def default(v):
    """A parameter's start value from the model description, as Python."""
    if v.type == "Real":
        return float(v.start)
    if v.type in ("Integer", "Enumeration"):
        return int(v.start)
    if v.type == "Boolean":
        return v.start in ("true", "1")
    return v.start


def enumeration_items(v):
    return {i.name: int(i.value) for i in v.declaredType.items} if v.type == "Enumeration" else {}


def shown(value):
    """A value of the file as the user wrote it (TOML's words, not Python's
    repr: true, a quoted string, a date), cut short where it is long."""
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, str):
        text = '"' + value + '"'
    elif isinstance(value, (int, float)):
        text = str(value)
    elif isinstance(value, list):
        text = "[" + ", ".join(shown(x) for x in value) + "]"
    else:
        text = value.isoformat() if hasattr(value, "isoformat") else str(value)
    return text if len(text) <= 40 else text[:37] + "..."


def convert(where, v, value):
    """The file's value as the FMU's type, or BridgeFileError."""
    if v.type == "Real":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise BridgeFileError(f"{where}: {v.name} must be a number in {unit(v) or 'units of 1'}, got {shown(value)}")
        try:
            return float(value)
        except OverflowError:
            raise BridgeFileError(f"{where}: {v.name} = {shown(value)} is beyond any floating-point number") from None
    if v.type == "Boolean":
        if not isinstance(value, bool):
            raise BridgeFileError(f"{where}: {v.name} must be true or false, got {shown(value)}")
        return value
    if v.type == "Enumeration":
        items = enumeration_items(v)
        by_name = {n.lower(): i for n, i in items.items()}  # as a sweep reads them: SquirrelCage too
        if isinstance(value, str) and value.lower() in by_name:
            return by_name[value.lower()]
        if isinstance(value, int) and not isinstance(value, bool) and value in items.values():
            return value
        choices = ", ".join(f"{n} ({i})" for n, i in items.items())
        raise BridgeFileError(f"{where}: {v.name} must be one of {choices}, got {shown(value)}")
    if v.type == "Integer":
        if isinstance(value, bool) or not isinstance(value, int):
            raise BridgeFileError(f"{where}: {v.name} must be an integer, got {shown(value)}")
        return value
    return value


def read(path, md):
    """Reads and checks a bridge file. Returns {name: value} of what the file
    gives (in the FMU's types), or raises BridgeFileError."""
    where = os.path.basename(path)
    try:
        with open(path, "rb") as f:
            table = tomllib.load(f)
    except FileNotFoundError:
        raise BridgeFileError(f"{path}: no such bridge file") from None
    except IsADirectoryError:
        raise BridgeFileError(f"{path}: a directory, not a bridge file") from None
    except OSError as e:
        raise BridgeFileError(f"{path}: cannot be read ({e.strerror})") from None
    except UnicodeDecodeError as e:
        raise BridgeFileError(f"{where}: not UTF-8 text (byte {e.start}); TOML files are UTF-8") from None
    except tomllib.TOMLDecodeError as e:
        # tomllib's message ends with "(at line L, column C)".
        raise BridgeFileError(f"{where}: TOML syntax error: {e}") from None
    known = parameters(md)
    everything = {v.name: v for v in md.modelVariables}
    given = {}
    for name, value in flatten(table).items():
        if name in SET_BY_THE_JOB:
            raise BridgeFileError(f"{where}: {name} cannot be set in a bridge file: {SET_BY_THE_JOB[name]}")
        if name not in known:
            if name in everything:
                causality = everything[name].causality
                article = "an" if causality[0] in "aeiou" else "a"
                raise BridgeFileError(f"{where}: {name} is {article} {causality} of the FMU, "
                                      f"not a parameter: a bridge file gives parameters only")
            close = difflib.get_close_matches(name, [n for n in known if n not in SET_BY_THE_JOB], n=1, cutoff=0.0)
            hint = f"; did you mean {close[0]}?" if close else ""
            raise BridgeFileError(f"{where}: unknown variable {name}{hint}")
        given[name] = convert(where, known[name], value)
    if given.get("drive") == enumeration_items(known["drive"]).get("external"):
        raise BridgeFileError(f"{where}: drive = external takes its torque from a coupled model's driveTorque "
                              f"input, which the job does not have: give the bridge's own law "
                              f"(constant, squirrelCage or slipRing)")
    return given


def effective(given, md):
    """Every parameter's value for this bridge: the file's, or the FMU's default."""
    return {name: given.get(name, default(v)) for name, v in parameters(md).items()}


def m1max(p):
    """The drive's largest torque: M1 for the constant drive, the breakdown
    torque motor.Mbd for the motors (docs/model.md §5)."""
    return p["M1"] if p["drive"] == 1 else p["motor.Mbd"]


def period(p):
    """The period of the drive line's swing, 2 pi / sqrt(k/J1 + k/J2) [s], or
    None for data without one (which the FMU refuses)."""
    rate = p["k"] / p["J1"] + p["k"] / p["J2"] if p["J1"] > 0 and p["J2"] > 0 and p["k"] > 0 else math.nan
    return 2 * math.pi / math.sqrt(rate) if math.isfinite(rate) and rate > 0 else None


def weak_drive(p):
    """Why the results of a drive too weak to open the bridge are no design
    case, or None: its largest torque M1max below the load M2 (opening)."""
    largest = m1max(p)
    if p["direction"] == 2 or largest >= p["M2"]:
        return None
    deck = ("leaves the deck on its supports" if not p["preloaded"] else
            "runs the deck below its closed position (the model has no supports with preloaded = true)")
    return (f"the drive's largest torque M1max = {largest:g} N.m is below the load M2 = {p['M2']:g} N.m: it cannot "
            f"open the bridge. Load case 1 then {deck}, the accelerating run decelerates, and the rules, built on "
            f"Ma = M1max - M2 < 0, bound nothing")
