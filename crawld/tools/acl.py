"""`crawld acl`: a lab's zenoh router config with one set of credentials per robot, generated
from a list of robots, operators and viewers (deploy/install.sh --robots calls it).

The shipped config/zenoh/router.json5 is the one-robot template: its rules are written for
`crawl/*/…` and its policies for three users (operator, daemon, bridge). Here every rule is
instantiated once per robot with `crawl/{robot}/…`, so
- `daemon-R` and `bridge-R` may only do, under `crawl/R/**`, what the template lets the daemon
  and the bridge do (nao1's bridge cannot publish a sensor sample or a command for nao2);
- an operator is granted robots by name (or `*`, every robot) and commands only those;
- a viewer reads status, state, bridge status and liveliness of every robot and commands none.
Nothing else changes: authentication (usrpwd), default deny, no gossip. Each user gets a client
json5 (the template's daemon/bridge/operator one with its username and password).
"""

from __future__ import annotations

import json
import re
import secrets
import sys
from pathlib import Path

import zenoh

ROOT = Path(__file__).resolve().parents[2]
TEMPLATES = ROOT / "config" / "zenoh"
NAME = re.compile(r"^[A-Za-z0-9_-]{1,32}$")  # a robot or user name: one key chunk, no wildcard
# what a viewer may do: the operator's observing rules, never its command rule
VIEWER_RULES = ("operator-observe", "operator-updates")
VIEWER_REPLIES = {"id": "viewer-replies", "permission": "allow", "flows": ["egress"],
                  "messages": ["reply"], "key_exprs": ["crawl/*/status", "crawl/*/bridge/status"]}
# Rules kept for every robot: the router telling daemon-R of a subscription matches the
# subscriber's key expression (crawl/*/state for a fleet view), which crawl/R/state would
# not include. It lets daemon-R publish nothing more (its puts stay under crawl/R/).
WIDE_RULES = ("daemon-state-subscribers",)


_JSON5 = re.compile(r"""
    (?P<skip>\s+|//[^\n]*|/\*.*?\*/)                   # blanks and comments
  | (?P<string>"(?:[^"\\\n]|\\.)*")                     # double-quoted, as in JSON
  | (?P<key>[A-Za-z_$][A-Za-z0-9_$]*)(?=\s*:)            # an unquoted key
  | (?P<comma>,)(?=(?:\s|//[^\n]*|/\*.*?\*/)*[]}])      # a trailing comma
  | (?P<literal>[-+.0-9A-Za-z_]+|[][{}:,])               # numbers, true/false/null, punctuation
""", re.S | re.X)


def _json5(path: Path) -> dict:
    """A json5 file as a dict of what it sets, nothing else. The file is first read by zenoh's
    own config reader (the format it reads: a bad template fails here, with zenoh's reason),
    but its tree is not what is kept: zenoh fills in every default (the whole transport
    section: unicast, multicast, link, shared memory), and the lab's router.json5 says only what
    the template says. The subset of json5 our templates use is turned into JSON here:
    comments, unquoted keys, trailing commas."""
    text = path.read_text()
    zenoh.Config.from_json5(text)
    out, pos = [], 0
    while pos < len(text):
        m = _JSON5.match(text, pos)
        if m is None:
            raise ValueError(f"{path}: json5 beyond what crawld acl reads at offset {pos}: "
                             f"{text[pos:pos + 20]!r}")
        pos = m.end()
        if m.lastgroup == "key":
            out.append(json.dumps(m.group()))
        elif m.lastgroup in ("string", "literal"):
            out.append(m.group())
    return json.loads("".join(out))


def _scoped(rule: dict, scope: str) -> dict:
    """The template rule for one robot (scope: a name, or * for every robot)."""
    r = dict(rule)
    r["id"] = f"{rule['id']}@{scope}"
    r["key_exprs"] = [k.replace("crawl/*/", f"crawl/{scope}/", 1) for k in rule["key_exprs"]]
    return r


def router_acl(template: dict, robots: list[str], operators: dict[str, list[str]],
               viewers: list[str]) -> dict:
    """access_control for the lab: the template's rules per robot, one policy per user."""
    rules = {r["id"]: r for r in template["rules"]}
    by_role = {p["id"]: p["rules"] for p in template["policies"]}
    out_rules, subjects, policies = {}, [], []

    def grant(user: str, role_rules, scopes) -> None:
        ids = []
        for scope in scopes:
            for rid in role_rules:
                rule = _scoped(rules[rid] if rid in rules else VIEWER_REPLIES,
                               "*" if rid in WIDE_RULES else scope)
                out_rules[rule["id"]] = rule
                ids.append(rule["id"])
        subjects.append({"id": user, "usernames": [user]})
        policies.append({"id": user, "rules": ids, "subjects": [user]})

    for robot in robots:
        grant(f"daemon-{robot}", by_role["daemon"], [robot])
        grant(f"bridge-{robot}", by_role["bridge"], [robot])
    for user, granted in operators.items():
        grant(user, by_role["operator"], ["*"] if "*" in granted else granted)
    for user in viewers:
        grant(user, [*VIEWER_RULES, "viewer-replies"], ["*"])
    return {"enabled": True, "default_permission": "deny", "rules": list(out_rules.values()),
            "subjects": subjects, "policies": policies}


def generate(robots: list[str], operators: dict[str, list[str]], viewers: list[str],
             users_file: str, passwords: dict[str, str] | None = None,
             templates: Path = TEMPLATES) -> dict[str, str]:
    """File name → text: router.json5, users.txt and one client json5 per user."""
    for name in [*robots, *operators, *viewers]:
        if not NAME.match(name):
            raise ValueError(f"name {name!r}: allowed: 1-32 of A-Z a-z 0-9 _ -")
    _unique(robots, operators, viewers)
    for user, granted in operators.items():
        unknown = [g for g in granted if g != "*" and g not in robots]
        if unknown or not granted:
            raise ValueError(f"operator {user}: robots {granted}: allowed: {robots} or *")
    router = _json5(templates / "router.json5")
    router["access_control"] = router_acl(router["access_control"], robots, operators, viewers)
    router["transport"]["auth"]["usrpwd"]["dictionary_file"] = users_file
    pw = dict(passwords or {})
    files = {"router.json5": json.dumps(router, indent=2) + "\n"}
    roles = [(f"{role}-{r}", role) for r in robots for role in ("daemon", "bridge")]
    roles += [(u, "operator") for u in [*operators, *viewers]]
    for user, role in roles:
        client = _json5(templates / f"{role}.json5")
        client.pop("access_control", None)
        client.pop("listen", None)
        pw.setdefault(user, secrets.token_urlsafe(18))
        client["transport"] = {"auth": {"usrpwd": {"user": user, "password": pw[user]}}}
        files[f"{user}.json5"] = json.dumps(client, indent=2) + "\n"
    files["users.txt"] = "".join(f"{u}:{pw[u]}\n" for u, _ in roles)
    return files


def _unique(robots: list[str], operators, viewers: list[str]) -> None:
    """Every user once. An operator or viewer named like a robot's generated user (daemon-R,
    bridge-R), or like another operator or viewer, would be two roles with one password and
    one client file (the second overwriting the first), and two subjects of one id in the
    router.json5, which zenoh 1.10 refuses when the router starts ("Subject id must be
    unique"): said here, before anything is written, instead."""
    taken = {}
    for robot in robots:
        if f"daemon-{robot}" in taken:
            raise ValueError(f"--robots: {robot} given twice")
        taken.update({f"{role}-{robot}": f"robot {robot}'s {role} user"
                      for role in ("daemon", "bridge")})
    for flag, what, names in (("--operator", "an operator", operators),
                              ("--viewer", "a viewer", viewers)):
        for name in names:
            if taken.get(name) == what:
                raise ValueError(f"{flag} {name}: the name is given twice")
            if name in taken:
                raise ValueError(f"{flag} {name}: the name is already {taken[name]}; "
                                 "every user needs a name of its own")
            taken[name] = what


def _grants(items: list[str]) -> dict[str, list[str]]:
    out = {}
    for item in items:
        user, sep, robots = item.partition("=")
        if not sep:
            raise ValueError(f"--operator {item!r}: expected NAME=ROBOT[,ROBOT...] or NAME=*")
        if user in out:
            raise ValueError(f"--operator {user}: the name is given twice; grant its robots "
                             f"in one flag ({user}=R,R or {user}=*)")
        out[user] = [r for r in robots.split(",") if r]
    return out


def _read_passwords(path: Path) -> dict[str, str]:
    if not path.exists():
        return {}
    pairs = (line.split("=", 1) for line in path.read_text().splitlines()
             if "=" in line and not line.startswith("#"))
    return {user.strip(): pw.strip() for user, pw in pairs}


def main(args, cfg) -> int:
    keep = Path(args.passwords) if args.passwords else None
    try:
        robots = [r for r in args.robots.split(",") if r]
        if not robots:
            raise ValueError("--robots: at least one robot name")
        passwords = _read_passwords(keep) if keep else {}
        files = generate(robots, _grants(args.operator), args.viewer,
                         args.users_file or str(Path(args.out) / "users.txt"), passwords)
    except ValueError as e:
        print(f"crawld acl: {e}", file=sys.stderr)
        return 1
    if keep:  # the same passwords next time: a second install renders the same files
        users = dict(line.split(":", 1) for line in files["users.txt"].splitlines())
        text = ("# zenoh usrpwd passwords of the lab (crawld acl)\n"
                + "".join(f"{u}={pw}\n" for u, pw in users.items()))
        if not keep.exists() or keep.read_text() != text:  # untouched when nothing is new
            keep.parent.mkdir(parents=True, exist_ok=True)
            keep.write_text(text)
            keep.chmod(0o600)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        path = out / name
        path.write_text(text)
        path.chmod(0o644 if name == "router.json5" else 0o600)  # credentials: owner only
    print(f"crawld acl: {len(files)} files in {out} for robots {', '.join(robots)}")
    return 0
