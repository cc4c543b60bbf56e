"""PDDL reader: STRIPS domains and problems with `:typing`, `:negative-preconditions`, `:equality`.

Anything outside that fragment is rejected with a `PDDLError` that names the construct and the
line it is on, rather than being silently misread. Names are lower-cased (PDDL is
case-insensitive). An object declared twice with different types carries both types, which is
how multi-typed objects are written.
"""

from __future__ import annotations

from dataclasses import dataclass

from domains_store.model import (
    ROOT_TYPE,
    Action,
    Atom,
    Domain,
    Literal,
    Param,
    Predicate,
    Problem,
    TypeDef,
)
from domains_store.names import InvalidName

SUPPORTED_REQUIREMENTS = (":strips", ":typing", ":negative-preconditions", ":equality")


class PDDLError(ValueError):
    """Malformed or unsupported PDDL, with the line where it was found."""

    def __init__(self, message: str, line: int | None = None) -> None:
        self.line = line
        super().__init__(f"line {line}: {message}" if line is not None else message)


@dataclass
class _Tok:
    text: str
    line: int


@dataclass
class _List:
    items: list[_Tok | _List]
    line: int


_Node = _Tok | _List


def _tokenize(text: str) -> list[_Tok]:
    tokens: list[_Tok] = []
    line = 1
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c == "\n":
            line += 1
            i += 1
        elif c.isspace():
            i += 1
        elif c == ";":
            while i < n and text[i] != "\n":
                i += 1
        elif c in "()":
            tokens.append(_Tok(c, line))
            i += 1
        else:
            j = i
            while j < n and not text[j].isspace() and text[j] not in "();":
                j += 1
            tokens.append(_Tok(text[i:j].lower(), line))
            i = j
    return tokens


def _read(text: str) -> _List:
    tokens = _tokenize(text)
    if not tokens:
        raise PDDLError("empty input", 1)
    stack: list[_List] = []
    root: _List | None = None
    for tok in tokens:
        if tok.text == "(":
            node = _List([], tok.line)
            if stack:
                stack[-1].items.append(node)
            elif root is not None:
                raise PDDLError("text after the closing parenthesis of define", tok.line)
            else:
                root = node
            stack.append(node)
        elif tok.text == ")":
            if not stack:
                raise PDDLError("unbalanced ')'", tok.line)
            stack.pop()
        else:
            if not stack:
                raise PDDLError(f"unexpected {tok.text!r} outside parentheses", tok.line)
            stack[-1].items.append(tok)
    if stack:
        raise PDDLError(f"unclosed '(' opened on line {stack[-1].line}", stack[-1].line)
    assert root is not None
    return root


def _word(node: _Node, what: str) -> str:
    if not isinstance(node, _Tok):
        raise PDDLError(f"expected {what}, found a list", node.line)
    return node.text


def _name(node: _Node, what: str) -> str:
    text = _word(node, what)
    if text.startswith("?") or text.startswith(":"):
        raise PDDLError(f"expected {what}, found {text!r}", node.line)
    return text


def _lst(node: _Node, what: str) -> _List:
    if not isinstance(node, _List):
        raise PDDLError(f"expected {what} in parentheses, found {node.text!r}", node.line)
    return node


def _typed_list(items: list[_Node], variables: bool, line: int) -> list[tuple[str, str, int]]:
    """Parse `a b - t c` into (name, type, line) triples (untyped names get `object`)."""
    out: list[tuple[str, str, int]] = []
    pending: list[_Tok] = []
    i = 0
    while i < len(items):
        node = items[i]
        if isinstance(node, _List):
            raise PDDLError("unexpected list in a typed list", node.line)
        if node.text == "-":
            if i + 1 >= len(items):
                raise PDDLError("'-' without a type", node.line)
            t = items[i + 1]
            if isinstance(t, _List):
                head = t.items[0].text if t.items and isinstance(t.items[0], _Tok) else "?"
                if head == "either":
                    raise PDDLError(
                        "'either' types are not supported (requirement :typing only)", t.line
                    )
                raise PDDLError("expected a type name after '-'", t.line)
            if not pending:
                raise PDDLError("'-' with no names before it", node.line)
            out.extend((p.text, t.text, p.line) for p in pending)
            pending = []
            i += 2
            continue
        if variables != node.text.startswith("?"):
            kind = "a variable" if variables else "a name"
            raise PDDLError(f"expected {kind}, found {node.text!r}", node.line)
        pending.append(node)
        i += 1
    out.extend((p.text, ROOT_TYPE, p.line) for p in pending)
    return out


def _atom(node: _List) -> Atom:
    if not node.items:
        raise PDDLError("empty atom '()'", node.line)
    head = _word(node.items[0], "a predicate name")
    args = []
    for a in node.items[1:]:
        args.append(_word(a, "a term"))
    try:
        return Atom(head, tuple(args))
    except InvalidName as exc:
        raise PDDLError(str(exc), node.line) from exc


_UNSUPPORTED_CONNECTIVES = {
    "or": ":disjunctive-preconditions",
    "imply": ":disjunctive-preconditions",
    "exists": ":existential-preconditions",
    "forall": ":universal-preconditions",
    "when": ":conditional-effects",
    "increase": ":action-costs",
    "decrease": ":action-costs",
    "assign": ":numeric-fluents",
}


def _literals(node: _Node, what: str, allow_equality: bool = True) -> list[Literal]:
    """Parse a conjunction of literals (`(and ...)`, one literal, or `()`)."""
    n = _lst(node, what)
    if not n.items:
        return []
    head = n.items[0]
    if isinstance(head, _Tok) and head.text == "and":
        out: list[Literal] = []
        for item in n.items[1:]:
            out.extend(_literals(item, what, allow_equality))
        return out
    if isinstance(head, _Tok) and head.text in _UNSUPPORTED_CONNECTIVES:
        req = _UNSUPPORTED_CONNECTIVES[head.text]
        raise PDDLError(f"'{head.text}' needs requirement {req}, which is not supported", n.line)
    if isinstance(head, _Tok) and head.text == "not":
        if len(n.items) != 2:
            raise PDDLError("'not' takes exactly one atom", n.line)
        inner = _lst(n.items[1], "an atom under 'not'")
        if (
            inner.items
            and isinstance(inner.items[0], _Tok)
            and inner.items[0].text in ("not", "and")
        ):
            raise PDDLError("'not' must wrap an atom", inner.line)
        atom = _atom(inner)
        _check_connective(atom, inner.line, allow_equality)
        return [Literal(atom, False)]
    atom = _atom(n)
    _check_connective(atom, n.line, allow_equality)
    return [Literal(atom, True)]


def _check_connective(atom: Atom, line: int, allow_equality: bool) -> None:
    if atom.predicate in _UNSUPPORTED_CONNECTIVES:
        req = _UNSUPPORTED_CONNECTIVES[atom.predicate]
        raise PDDLError(f"'{atom.predicate}' needs requirement {req}, which is not supported", line)
    if atom.predicate == "=" and not allow_equality:
        raise PDDLError("equality is not allowed here", line)


def _requirements(node: _List) -> tuple[str, ...]:
    reqs = []
    for item in node.items[1:]:
        r = _word(item, "a requirement")
        if r not in SUPPORTED_REQUIREMENTS:
            raise PDDLError(
                f"requirement {r} is not supported (supported: {' '.join(SUPPORTED_REQUIREMENTS)})",
                item.line,
            )
        reqs.append(r)
    return tuple(reqs)


def _header(root: _List, kind: str) -> str:
    if len(root.items) < 2 or not isinstance(root.items[0], _Tok) or root.items[0].text != "define":
        raise PDDLError("expected (define ...)", root.line)
    head = _lst(root.items[1], f"({kind} name)")
    if len(head.items) != 2 or _word(head.items[0], kind) != kind:
        raise PDDLError(f"expected ({kind} name)", head.line)
    return _checked(_name(head.items[1], f"a {kind} name"), head.line, f"{kind} name")


def _checked(name: str, line: int, what: str) -> str:
    from domains_store.names import check_name

    try:
        return check_name(name, what)
    except InvalidName as exc:
        raise PDDLError(str(exc), line) from exc


def parse_domain(text: str) -> Domain:
    """Parse a PDDL domain; raise PDDLError naming the line of anything unsupported."""
    root = _read(text)
    name = _header(root, "domain")
    requirements: tuple[str, ...] = ()
    types: dict[str, TypeDef] = {}
    constants: list[tuple[str, str]] = []
    predicates: list[Predicate] = []
    actions: list[Action] = []
    for section in root.items[2:]:
        sec = _lst(section, "a domain section")
        if not sec.items:
            raise PDDLError("empty section", sec.line)
        key = _word(sec.items[0], "a section keyword")
        if key == ":requirements":
            requirements = _requirements(sec)
        elif key == ":types":
            for tname, parent, line in _typed_list(sec.items[1:], variables=False, line=sec.line):
                if tname == ROOT_TYPE:
                    continue
                try:
                    types[tname] = TypeDef(tname, parent)
                except InvalidName as exc:
                    raise PDDLError(str(exc), line) from exc
        elif key == ":constants":
            for cname, ctype, line in _typed_list(sec.items[1:], variables=False, line=sec.line):
                constants.append((_checked(cname, line, "constant name"), ctype))
        elif key == ":predicates":
            for p in sec.items[1:]:
                plist = _lst(p, "a predicate declaration")
                if not plist.items:
                    raise PDDLError("empty predicate declaration", plist.line)
                pname = _checked(
                    _name(plist.items[0], "a predicate name"), plist.line, "predicate name"
                )
                params = _params(plist.items[1:], plist.line)
                predicates.append(Predicate(pname, params))
        elif key == ":action":
            actions.append(_action(sec))
        else:
            raise PDDLError(f"section {key} is not supported", sec.line)
    # Parents mentioned only as parents (e.g. logistics' `place`) are types too.
    for t in list(types.values()):
        if t.parent != ROOT_TYPE and t.parent not in types:
            types[t.parent] = TypeDef(t.parent, ROOT_TYPE)
    domain = Domain(
        name=name,
        types=tuple(types.values()),
        predicates=tuple(predicates),
        actions=tuple(actions),
        constants=tuple(constants),
        requirements=requirements,
    )
    _validate_domain(domain, root.line)
    return domain


def _params(items: list[_Node], line: int) -> tuple[Param, ...]:
    out = []
    for vname, vtype, vline in _typed_list(items, variables=True, line=line):
        try:
            out.append(Param(vname, vtype))
        except InvalidName as exc:
            raise PDDLError(str(exc), vline) from exc
    return tuple(out)


def _action(sec: _List) -> Action:
    if len(sec.items) < 2:
        raise PDDLError("action without a name", sec.line)
    aname = _checked(_name(sec.items[1], "an action name"), sec.items[1].line, "action name")
    params: tuple[Param, ...] = ()
    pre: list[Literal] = []
    eff: list[Literal] = []
    rest = sec.items[2:]
    if len(rest) % 2:
        raise PDDLError(f"action {aname}: keyword without a value", sec.line)
    for k, v in zip(rest[0::2], rest[1::2], strict=True):
        key = _word(k, "an action keyword")
        if key == ":parameters":
            params = _params(_lst(v, "a parameter list").items, k.line)
        elif key == ":precondition":
            pre = _literals(v, "a precondition")
        elif key == ":effect":
            eff = _literals(v, "an effect", allow_equality=False)
        else:
            raise PDDLError(f"action {aname}: keyword {key} is not supported", k.line)
    try:
        return Action(aname, params, tuple(pre), tuple(eff))
    except ValueError as exc:
        raise PDDLError(str(exc), sec.line) from exc


def _validate_domain(domain: Domain, line: int) -> None:
    h = domain.hierarchy
    preds = {p.name: p for p in domain.predicates}
    for p in domain.predicates:
        for prm in p.params:
            if not h.known(prm.type):
                raise PDDLError(f"predicate {p.name}: unknown type {prm.type}", line)
    for a in domain.actions:
        for prm in a.parameters:
            if not h.known(prm.type):
                raise PDDLError(f"action {a.name}: unknown type {prm.type}", line)
        for lit in (*a.preconditions, *a.effects):
            if lit.atom.predicate == "=":
                continue
            decl = preds.get(lit.atom.predicate)
            if decl is None:
                raise PDDLError(f"action {a.name}: unknown predicate {lit.atom.predicate}", line)
            if decl.arity != len(lit.atom.args):
                raise PDDLError(
                    f"action {a.name}: {lit} has {len(lit.atom.args)} arguments, "
                    f"{decl.name} takes {decl.arity}",
                    line,
                )


def parse_problem(text: str, domain: Domain | None = None) -> Problem:
    """Parse a PDDL problem; with `domain`, also check predicates, arities and types."""
    root = _read(text)
    name = _header(root, "problem")
    domain_name = ""
    objects: dict[str, list[str]] = {}
    init: set[Atom] = set()
    goal: list[Literal] = []
    for section in root.items[2:]:
        sec = _lst(section, "a problem section")
        if not sec.items:
            raise PDDLError("empty section", sec.line)
        key = _word(sec.items[0], "a section keyword")
        if key == ":domain":
            if len(sec.items) != 2:
                raise PDDLError("expected (:domain name)", sec.line)
            domain_name = _checked(_name(sec.items[1], "a domain name"), sec.line, "domain name")
        elif key == ":requirements":
            _requirements(sec)
        elif key == ":objects":
            for oname, otype, line in _typed_list(sec.items[1:], variables=False, line=sec.line):
                _checked(oname, line, "object name")
                _checked(otype, line, "type name")
                types = objects.setdefault(oname, [])
                if otype not in types:
                    types.append(otype)
        elif key == ":init":
            for item in sec.items[1:]:
                lit_node = _lst(item, "an initial atom")
                if (
                    lit_node.items
                    and isinstance(lit_node.items[0], _Tok)
                    and lit_node.items[0].text == "="
                ):
                    raise PDDLError("numeric initial values need :numeric-fluents", lit_node.line)
                atom = _atom(lit_node)
                if not atom.is_ground:
                    raise PDDLError(f"initial atom {atom} has a variable", lit_node.line)
                init.add(atom)
        elif key == ":goal":
            if len(sec.items) != 2:
                raise PDDLError("expected (:goal formula)", sec.line)
            goal = _literals(sec.items[1], "a goal")
        elif key == ":metric":
            raise PDDLError(":metric needs :action-costs, which is not supported", sec.line)
        else:
            raise PDDLError(f"section {key} is not supported", sec.line)
    if not domain_name:
        raise PDDLError("problem has no (:domain ...)", root.line)
    # An object declared both untyped and typed keeps only the real types.
    objs = tuple(
        (o, tuple(t for t in ts if t != ROOT_TYPE) or (ROOT_TYPE,)) for o, ts in objects.items()
    )
    problem = Problem(name, domain_name, objs, frozenset(init), tuple(goal))
    if domain is not None:
        check_problem(problem, domain)
    return problem


def check_problem(problem: Problem, domain: Domain) -> None:
    """Raise PDDLError if the problem uses unknown predicates, objects or types."""
    h = domain.hierarchy
    known = dict(problem.objects)
    for c, t in domain.constants:
        known.setdefault(c, (t,))
    for obj, types in problem.objects:
        for t in types:
            if not h.known(t):
                raise PDDLError(f"object {obj}: unknown type {t}")
    preds = {p.name: p for p in domain.predicates}
    for what, atoms in (
        ("initial atom", sorted(problem.init)),
        ("goal", [lit.atom for lit in problem.goal]),
    ):
        for atom in atoms:
            if atom.predicate == "=":
                continue
            decl = preds.get(atom.predicate)
            if decl is None:
                raise PDDLError(f"{what} {atom}: unknown predicate {atom.predicate}")
            if decl.arity != len(atom.args):
                raise PDDLError(f"{what} {atom}: {decl.name} takes {decl.arity} arguments")
            for a in atom.args:
                if a.startswith("?"):
                    raise PDDLError(f"{what} {atom}: variables are not allowed")
                if a not in known:
                    raise PDDLError(f"{what} {atom}: unknown object {a}")


def parse_literals(text: str) -> list[Literal]:
    """Parse a goal written as PDDL literals: `(on a b)`, `(and (on a b) (not (p c)))`, or
    several literals side by side."""
    stripped = text.strip()
    if not stripped:
        raise PDDLError("empty goal", 1)
    root = _read(f"({stripped})")
    out: list[Literal] = []
    for item in root.items:
        out.extend(_literals(item, "a goal literal"))
    for lit in out:
        if not lit.atom.is_ground:
            raise PDDLError(f"goal {lit} has a variable; name objects instead", 1)
    return out
