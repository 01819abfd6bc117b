"""The page `dvc plots show` writes, with its JavaScript inside it: .dvc/plots/offline.html.

DVC's own page loads vega, vega-lite and vega-embed from a CDN when it is opened, so offline it
is blank. `.dvc/config` names this file as DVC's `plots.html_template` instead: the three
libraries from the npm registry, as `.dvc/plots/package-lock.json` pins them, written inline
(with each one's version and SHA-256 in a comment). Written, after a change to
`.dvc/plots/package.json`, by

    cd .dvc/plots && npm ci --ignore-scripts && python -m seepp.report.plots_page node_modules
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

PAGE = Path(".dvc/plots/offline.html")
LIBRARIES = (("vega", "build/vega.min.js"), ("vega-lite", "build/vega-lite.min.js"),
             ("vega-embed", "build/vega-embed.min.js"))  # in the order each needs the ones before it


def page(node_modules: Path) -> str:
    """The template: DVC fills `{plot_divs}`; no `{scripts}`, so DVC's CDN tags have nowhere to go."""
    scripts = []
    for name, path in LIBRARIES:
        version = json.loads((node_modules / name / "package.json").read_text())["version"]
        code = (node_modules / name / path).read_text()
        if "</script" in code:  # it would end the inline script early
            raise ValueError(f"{name}/{path} holds '</script': it cannot be written inline")
        digest = hashlib.sha256(code.encode()).hexdigest()
        scripts.append(f"<!-- {name} {version}, {path}, sha256 {digest} -->\n<script>{code}</script>")
    return ("<!DOCTYPE html>\n<html>\n<head>\n<meta charset=\"utf-8\">\n{refresh_tag}\n<title>See-PP plots</title>\n"
            + "\n".join(scripts)
            + "\n<style>body{font-family:sans-serif}table{border-spacing:15px}</style>\n</head>\n"
              "<body>\n{plot_divs}\n</body>\n</html>\n")


if __name__ == "__main__":
    PAGE.write_text(page(Path(sys.argv[1])))
    print(f"{PAGE}: {PAGE.stat().st_size // 1024} KiB")
