"""Small pieces the sub-commands share."""
from __future__ import annotations

import re
import textwrap

# The library's parameter names and the flags that set them: messages name parameters, and the
# command line says them as flags. ``name=`` forms are for names too common to replace bare.
FLAGS = {"mass_kg": "--mass", "mass_sd_kg": "--mass-sd", "sag_m": "--sag", "start_s": "--start", "end_s": "--end",
         "skip_rows": "--skip-rows", "time_unit": "--time-unit", "duration_s": "--duration",
         "plan_start_s": "--plan-start", "load_kg": "--load-kg", "span_sag_m": "--span-sag", "node_s": "--node",
         "rate_hz": "--rate", "listen_s": "--listen", "fmt": "--format", "k_N_m": "--k", "c_Ns_m": "--c"}
KEYWORDS = {"signal": "--signal", "modes": "--modes", "method": "--method", "offset": "--offset",
            "time": "--time", "rig": "--rig", "forcing": "--forcing", "plan": "--plan", "experiment": "--experiment",
            "sep": "--sep", "decimal": "--decimal", "header": "--no-header"}
LITERALS = {"force=True": "--force", "overwrite=True": "--force"}
# a key after "[section] " or in quotes is a config file's, not a flag the user typed
_BARE = re.compile(r"(?<!\] )(?<!')\b(" + "|".join(FLAGS) + r")\b(=)?")
_KW = re.compile(r"\b(" + "|".join(KEYWORDS) + r")=")


def flagify(message: str, overrides: dict | None = None) -> str:
    """A library message with its parameter names said as the command line's flags.

    ``overrides`` maps a parameter to a command's own spelling of it (``olident record --sag-m``).
    """
    for lib, flag in (overrides or {}).items():
        message = re.sub(rf"\b{lib}\b=?", flag + " ", message).replace(flag + "  ", flag + " ")
    for lib, flag in LITERALS.items():
        message = message.replace(lib, flag)
    message = _BARE.sub(lambda m: FLAGS[m.group(1)] + (" " if m.group(2) else ""), message)
    return _KW.sub(lambda m: KEYWORDS[m.group(1)] + ("" if m.end() == len(message) or message[m.end()] in " ),;"
                                                     else " "), message)


def describe(examples: str, text: str, width: int = 100) -> str:
    """A sub-command's description: its examples verbatim, then the prose wrapped (argparse's raw
    formatter keeps the examples' layout but would not wrap the prose)."""
    return examples + "\n" + textwrap.fill(text, width)
