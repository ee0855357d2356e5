#!/usr/bin/env python3
"""Every command line the README and docs/ show is one the engine takes: each `engine COMMAND`
in a code block or an inline code span names a command of `engine --help`, and each of its
--options is one that `engine COMMAND --help` lists.

    doc_commands.py ENGINE SOURCE_DIR
"""
import re
import subprocess
import sys
from pathlib import Path

CALL = re.compile(r"(?:^|[\s/(])engine\s+([a-z]+)((?:\s+[^\s`|;&]+)*)")


def code_of(text):
    """The lines of a page's shell blocks (continuations joined, comments cut) and its inline code
    spans."""
    out, fence = [], None
    for line in text.replace("\\\n", " ").splitlines():
        if line.lstrip().startswith("```"):
            fence = line.strip()[3:] if fence is None else None
        elif fence is not None:
            if fence in ("sh", "bash", "shell", "console"):
                out.append(line.split(" #")[0])
        else:
            out += re.findall(r"`([^`]+)`", line)
    return out


def main():
    engine, source = sys.argv[1], Path(sys.argv[2])
    top = subprocess.run([engine, "--help"], capture_output=True, text=True, check=True).stdout
    commands = set(re.findall(r"^  ([a-z]+) ", top, re.MULTILINE))
    helps, problems, seen = {}, [], 0
    for page in [source / "README.md", *sorted((source / "docs").glob("*.md"))]:
        for code in code_of(page.read_text()):
            for command, rest in CALL.findall(code):
                seen += 1
                where = f"{page.relative_to(source)}: `engine {command}{rest}`"
                if command not in commands:
                    problems.append(f"{where}: no command '{command}'")
                    continue
                if command not in helps:
                    helps[command] = subprocess.run([engine, command, "--help"], capture_output=True, text=True,
                                                    check=True).stdout
                for option in re.findall(r"(?<![\w-])(--[a-z][a-z0-9-]*)", rest):
                    if not re.search(rf"(?<![\w-]){re.escape(option)}(?![\w-])", helps[command]):
                        problems.append(f"{where}: engine {command} has no option {option}")
    for p in problems:
        print(p)
    print(f"{seen} command lines in README.md and docs/, {len(problems)} not taken by the engine")
    sys.exit(1 if problems or seen < 20 else 0)


if __name__ == "__main__":
    main()
