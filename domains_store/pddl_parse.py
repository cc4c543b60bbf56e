"""PDDL reader: the classical fragment real domains use.

STRIPS with `:typing` (including `either` types of parameters), `:negative-preconditions`,
`:equality`, `:constants`, and `:action-costs` (`(increase (total-cost) c)` with a constant or a
static function of the action's terms, and `(:metric minimize (total-cost))`). Anything outside
that fragment (conditional or universal effects, quantified or disjunctive conditions, derived
predicates, numeric fluents beyond total-cost, durative actions) is rejected with a `PDDLError`
that names the construct and the line it is on, rather than being silently misread. Names are
lower-cased (PDDL is case-insensitive). An object declared twice with different types carries
both types, which is how multi-typed objects are written.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass

from domains_store.model import (
    ROOT_TYPE,
    Action,
    Atom,
    Cost,
    Domain,
    Literal,
    Param,
    Predicate,
    Problem,
    TypeDef,
    TypeHierarchy,
    UniversalDelete,
)
from domains_store.names import InvalidName

SUPPORTED_REQUIREMENTS = (
    ":strips",
    ":typing",
    ":negative-preconditions",
    ":equality",
    ":action-costs",
)
# Requirements that may be declared as long as what they allow is not used (a domain that says
# :adl but is written in STRIPS is fine); a construct outside the fragment is rejected where it
# appears.
_DECLARABLE_REQUIREMENTS = (
    ":adl",
    ":disjunctive-preconditions",
    ":existential-preconditions",
    ":universal-preconditions",
    ":quantified-preconditions",
    ":conditional-effects",
    ":derived-predicates",
    ":numeric-fluents",
    ":fluents",
    ":object-fluents",
)
TOTAL_COST = "total-cost"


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


def _sections(root: _List, what: str) -> Iterator[tuple[str, _List]]:
    """(keyword, section) of each section of a `(define ...)` after its name, in order;
    PDDLError at the first that is not `what` in parentheses, is empty, or has no keyword."""
    for section in root.items[2:]:
        sec = _lst(section, what)
        if not sec.items:
            raise PDDLError("empty section", sec.line)
        yield _word(sec.items[0], "a section keyword"), sec


def _union_type(node: _List, unions: dict[str, tuple[str, ...]] | None, where: str) -> str:
    """The synthetic type name of `(either a b ...)`, recorded in `unions`."""
    head = node.items[0].text if node.items and isinstance(node.items[0], _Tok) else "?"
    if head != "either":
        raise PDDLError("expected a type name after '-'", node.line)
    if unions is None:
        raise PDDLError(f"'either' types are supported for parameters only, not {where}", node.line)
    members: list[str] = []
    for m in node.items[1:]:
        name = _checked(_name(m, "a type name in 'either'"), node.line, "type name")
        if name not in members:
            members.append(name)
    if not members:
        raise PDDLError("'either' without types", node.line)
    if len(members) == 1:
        return members[0]
    members.sort()
    union = _checked("either--" + "--".join(members), node.line, "either type")
    unions[union] = tuple(members)
    return union


def _typed_list(
    items: list[_Node],
    variables: bool,
    line: int,
    unions: dict[str, tuple[str, ...]] | None = None,
    where: str = "here",
) -> list[tuple[str, str, int]]:
    """Parse `a b - t c` into (name, type, line) triples (untyped names get `object`).

    `- t` with no names before it declares nothing (Fast Downward accepts it too). An
    `(either ...)` type is allowed only when `unions` is given; it collects them."""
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
            tname = _union_type(t, unions, where) if isinstance(t, _List) else t.text
            out.extend((p.text, tname, p.line) for p in pending)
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


#: Heads of formulas outside the fragment, and what they are.
_UNSUPPORTED_CONNECTIVES = {
    "or": "disjunctive conditions (:disjunctive-preconditions)",
    "imply": "disjunctive conditions (:disjunctive-preconditions)",
    "exists": "existential conditions (:existential-preconditions)",
    "forall": "universal conditions (:universal-preconditions)",
    "when": "conditional effects (:conditional-effects)",
    "increase": "numeric fluents beyond total-cost (:numeric-fluents)",
    "decrease": "numeric fluents (:numeric-fluents)",
    "assign": "numeric fluents (:numeric-fluents)",
    "scale-up": "numeric fluents (:numeric-fluents)",
    "scale-down": "numeric fluents (:numeric-fluents)",
    "<": "numeric conditions (:numeric-fluents)",
    ">": "numeric conditions (:numeric-fluents)",
    "<=": "numeric conditions (:numeric-fluents)",
    ">=": "numeric conditions (:numeric-fluents)",
    "preference": "preferences (:preferences)",
}


def _unsupported(head: str, line: int) -> PDDLError:
    return PDDLError(f"'{head}': {_UNSUPPORTED_CONNECTIVES[head]} is not supported", line)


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
        raise _unsupported(head.text, n.line)
    if isinstance(head, _Tok) and head.text == "=" and any(isinstance(a, _List) for a in n.items):
        raise PDDLError(
            "'=' on numeric terms: numeric conditions (:numeric-fluents) are not supported", n.line
        )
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
        raise _unsupported(atom.predicate, line)
    if atom.predicate == "=" and not allow_equality:
        raise PDDLError("equality is not allowed here", line)


def _effects(node: _Node) -> tuple[list[Literal], Cost | None, list[UniversalDelete]]:
    """Parse an action's effect: literals, at most one `(increase (total-cost) c)`, and
    universal deletes `(forall (?v - t ...) (not atom))` (a conjunction of deletes may stand
    under one `forall`; conditions, `when`, are outside the fragment)."""
    n = _lst(node, "an effect")
    items = n.items
    if items and isinstance(items[0], _Tok) and items[0].text == "and":
        parts = items[1:]
    else:
        parts = [n] if items else []
    literals: list[Literal] = []
    cost: Cost | None = None
    universal: list[UniversalDelete] = []
    for part in parts:
        p = _lst(part, "an effect")
        head = p.items[0] if p.items else None
        if isinstance(head, _Tok) and head.text == "increase":
            if cost is not None:
                raise PDDLError("a second total-cost effect in one action", p.line)
            cost = _cost_effect(p)
        elif isinstance(head, _Tok) and head.text == "forall":
            universal.extend(_universal_effect(p))
        elif isinstance(head, _Tok) and head.text == "and":
            sub, sub_cost, sub_universal = _effects(p)
            literals.extend(sub)
            universal.extend(sub_universal)
            if sub_cost is not None:
                if cost is not None:
                    raise PDDLError("a second total-cost effect in one action", p.line)
                cost = sub_cost
        else:
            literals.extend(_literals(p, "an effect", allow_equality=False))
    return literals, cost, universal


def _universal_effect(node: _List) -> list[UniversalDelete]:
    """`(forall (?v - t ...) (not atom))` or a conjunction of such deletes under one forall."""
    if len(node.items) != 3:
        raise PDDLError("'forall' takes a variable list and an effect", node.line)
    variables = _params(_lst(node.items[1], "a variable list").items, node.line)
    if not variables:
        raise PDDLError("'forall' without variables", node.line)
    body = _lst(node.items[2], "an effect")
    head = body.items[0] if body.items else None
    if isinstance(head, _Tok) and head.text in ("when", "forall"):
        raise (
            _unsupported(head.text, body.line)
            if head.text == "when"
            else PDDLError("nested 'forall' effects are not supported", body.line)
        )
    literals = _literals(body, "a universal effect", allow_equality=False)
    out = []
    for lit in literals:
        if lit.positive:
            raise PDDLError(
                f"universal effect {lit}: only deletes may stand under 'forall' "
                "(universal adds are not supported)",
                body.line,
            )
        used = tuple(v for v in variables if v.name in lit.atom.args)
        if not used:
            raise PDDLError(
                f"universal effect (not {lit.atom}) uses none of its variables", body.line
            )
        out.append(UniversalDelete(used, lit.atom))
    return out


def _cost_effect(node: _List) -> Cost:
    """`(increase (total-cost) N)` or `(increase (total-cost) (f t ...))`."""
    if len(node.items) != 3:
        raise PDDLError("'increase' takes a function and a value", node.line)
    target = node.items[1]
    if not (
        isinstance(target, _List)
        and len(target.items) == 1
        and isinstance(target.items[0], _Tok)
        and target.items[0].text == TOTAL_COST
    ):
        raise _unsupported("increase", node.line)
    value = node.items[2]
    if isinstance(value, _Tok):
        return Cost(constant=_cost_number(value.text, value.line))
    if not value.items or not all(isinstance(x, _Tok) for x in value.items):
        raise PDDLError(
            "a cost must be a number or a function of the action's terms "
            "(arithmetic is numeric fluents, which are not supported)",
            value.line,
        )
    fname = _checked(_word(value.items[0], "a function name"), value.line, "function name")
    if fname in _UNSUPPORTED_CONNECTIVES or fname in ("+", "-", "*", "/"):
        raise PDDLError(
            f"'{fname}' in a cost: numeric fluents (:numeric-fluents) are not supported", value.line
        )
    args = tuple(_word(a, "a term") for a in value.items[1:])
    try:
        return Cost(function=fname, args=args)
    except ValueError as exc:
        raise PDDLError(str(exc), value.line) from exc


def _cost_number(text: str, line: int) -> int:
    """A non-negative integer cost (Fast Downward's restriction too)."""
    try:
        number = float(text)
    except ValueError:
        raise PDDLError(f"expected a number, found {text!r}", line) from None
    if number < 0 or number != int(number):
        raise PDDLError(f"action costs must be non-negative integers, found {text}", line)
    return int(number)


def _functions(sec: _List) -> list[Predicate]:
    """`(:functions (total-cost) - number (f ?x - t) - number ...)`."""
    out: list[Predicate] = []
    items = sec.items[1:]
    i = 0
    while i < len(items):
        node = items[i]
        if isinstance(node, _Tok):
            if node.text == "-" and i + 1 < len(items):
                kind = items[i + 1]
                if not isinstance(kind, _Tok) or kind.text != "number":
                    raise PDDLError(
                        "only numeric functions are supported (object fluents are not)", node.line
                    )
                i += 2
                continue
            raise PDDLError(f"unexpected {node.text!r} in :functions", node.line)
        if not node.items:
            raise PDDLError("empty function declaration", node.line)
        fname = _checked(_name(node.items[0], "a function name"), node.line, "function name")
        out.append(Predicate(fname, _params(node.items[1:], node.line)))
        i += 1
    return out


def _requirements(node: _List) -> tuple[str, ...]:
    reqs = []
    for item in node.items[1:]:
        r = _word(item, "a requirement")
        if r not in SUPPORTED_REQUIREMENTS and r not in _DECLARABLE_REQUIREMENTS:
            raise PDDLError(
                f"requirement {r} is not supported (supported: {' '.join(SUPPORTED_REQUIREMENTS)})",
                item.line,
            )
        if r in SUPPORTED_REQUIREMENTS:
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
    functions: list[Predicate] = []
    actions: list[Action] = []
    unions: dict[str, tuple[str, ...]] = {}
    lines: dict[str, int] = {}
    for key, sec in _sections(root, "a domain section"):
        if key == ":requirements":
            requirements = _requirements(sec)
        elif key == ":types":
            for tname, parent, line in _typed_list(
                sec.items[1:], variables=False, line=sec.line, where="in :types"
            ):
                if tname == ROOT_TYPE:
                    continue
                try:
                    types[tname] = TypeDef(tname, parent)
                except InvalidName as exc:
                    raise PDDLError(str(exc), line) from exc
        elif key == ":constants":
            for cname, ctype, line in _typed_list(
                sec.items[1:], variables=False, line=sec.line, where="constants"
            ):
                constants.append((_checked(cname, line, "constant name"), ctype))
        elif key == ":predicates":
            for p in sec.items[1:]:
                plist = _lst(p, "a predicate declaration")
                if not plist.items:
                    raise PDDLError("empty predicate declaration", plist.line)
                pname = _checked(
                    _name(plist.items[0], "a predicate name"), plist.line, "predicate name"
                )
                params = _params(plist.items[1:], plist.line, unions)
                predicates.append(Predicate(pname, params))
                lines[pname] = plist.line
        elif key == ":functions":
            functions.extend(_functions(sec))
        elif key == ":action":
            action = _action(sec, unions)
            actions.append(action)
            lines[action.name] = sec.line
        elif key == ":derived":
            raise PDDLError(
                "':derived': derived predicates (:derived-predicates) are not supported", sec.line
            )
        elif key == ":durative-action":
            raise PDDLError(
                "':durative-action': durative actions (:durative-actions) are not supported",
                sec.line,
            )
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
        functions=tuple(functions),
        unions=tuple(sorted(unions.items())),
    )
    _validate_domain(domain, root.line, lines)
    return domain


def _params(
    items: list[_Node], line: int, unions: dict[str, tuple[str, ...]] | None = None
) -> tuple[Param, ...]:
    out = []
    for vname, vtype, vline in _typed_list(
        items, variables=True, line=line, unions=unions, where="here"
    ):
        try:
            out.append(Param(vname, vtype))
        except InvalidName as exc:
            raise PDDLError(str(exc), vline) from exc
    return tuple(out)


def _action(sec: _List, unions: dict[str, tuple[str, ...]]) -> Action:
    if len(sec.items) < 2:
        raise PDDLError("action without a name", sec.line)
    aname = _checked(_name(sec.items[1], "an action name"), sec.items[1].line, "action name")
    params: tuple[Param, ...] = ()
    pre: list[Literal] = []
    eff: list[Literal] = []
    cost: Cost | None = None
    universal: list[UniversalDelete] = []
    rest = sec.items[2:]
    if len(rest) % 2:
        raise PDDLError(f"action {aname}: keyword without a value", sec.line)
    for k, v in zip(rest[0::2], rest[1::2], strict=True):
        key = _word(k, "an action keyword")
        if key == ":parameters":
            params = _params(_lst(v, "a parameter list").items, k.line, unions)
        elif key == ":precondition":
            pre = _literals(v, "a precondition")
        elif key == ":effect":
            eff, cost, universal = _effects(v)
        else:
            raise PDDLError(f"action {aname}: keyword {key} is not supported", k.line)
    try:
        return Action(
            aname, params, tuple(pre), tuple(eff), cost=cost, universal_deletes=tuple(universal)
        )
    except ValueError as exc:
        raise PDDLError(str(exc), sec.line) from exc


def _validate_domain(domain: Domain, line: int, lines: dict[str, int]) -> None:
    h = domain.hierarchy
    preds = {p.name: p for p in domain.predicates}
    funcs = {f.name: f for f in domain.functions}
    consts = {c for c, _ in domain.constants}
    for _, members in domain.unions:
        for m in members:
            if not h.known(m) or m in dict(domain.unions):
                raise PDDLError(f"unknown type {m} in (either ...)", line)
    for c, t in domain.constants:
        if not h.known(t):
            raise PDDLError(f"constant {c}: unknown type {t}", line)
    for p in domain.predicates:
        for prm in p.params:
            if not h.known(prm.type):
                raise PDDLError(f"predicate {p.name}: unknown type {prm.type}", lines.get(p.name))
    for a in domain.actions:
        where = lines.get(a.name, line)
        for prm in a.parameters:
            if not h.known(prm.type):
                raise PDDLError(f"action {a.name}: unknown type {prm.type}", where)
        for lit in (*a.preconditions, *a.effects):
            if lit.atom.predicate == "=":
                continue
            decl = preds.get(lit.atom.predicate)
            if decl is None:
                if lit.atom.predicate in funcs:
                    raise PDDLError(
                        f"action {a.name}: function {lit.atom.predicate} used as a condition: "
                        "numeric fluents (:numeric-fluents) are not supported",
                        where,
                    )
                raise PDDLError(f"action {a.name}: unknown predicate {lit.atom.predicate}", where)
            _check_args(a.name, str(lit), lit.atom.args, decl, consts, where)
        for u in a.universal_deletes:
            _check_universal(a.name, u, preds, consts, h, where)
        if a.cost is not None and a.cost.function:
            decl = funcs.get(a.cost.function)
            if decl is None:
                raise PDDLError(f"action {a.name}: undeclared function {a.cost.function}", where)
            _check_args(a.name, f"cost {a.cost}", a.cost.args, decl, consts, where)


def _check_universal(
    action: str,
    u: UniversalDelete,
    preds: dict[str, Predicate],
    consts: set[str],
    h: TypeHierarchy,
    line: int,
) -> None:
    """A universal delete's predicate is declared with its arity, its fixed terms are
    parameters or constants, and each variable's type is the predicate parameter's or wider
    (the fragment: what it deletes is every matching atom, so it needs no object list)."""
    decl = preds.get(u.atom.predicate)
    if decl is None:
        raise PDDLError(f"action {action}: unknown predicate {u.atom.predicate}", line)
    if decl.arity != len(u.atom.args):
        raise PDDLError(
            f"action {action}: {u.atom} has {len(u.atom.args)} arguments, "
            f"{decl.name} takes {decl.arity}",
            line,
        )
    own = {v.name: v.type for v in u.variables}
    for term, prm in zip(u.atom.args, decl.params, strict=True):
        vtype = own.get(term)
        if vtype is None:
            continue
        if not h.known(vtype):
            raise PDDLError(f"action {action}: unknown type {vtype} in {u}", line)
        if not h.is_subtype(prm.type, vtype):
            raise PDDLError(
                f"action {action}: in {u}, {term} ranges over {vtype}, narrower than "
                f"{decl.name}'s parameter type {prm.type} (a universal effect over a sub-type "
                "is not supported)",
                line,
            )
    _check_constants(action, tuple(t for t in u.atom.args if t not in own), consts, line)


def _check_args(
    action: str,
    what: str,
    args: tuple[str, ...],
    decl: Predicate,
    consts: set[str],
    line: int,
) -> None:
    """Nothing if `what` (a literal or the cost of `action`) has the arguments `args` that
    `decl` takes, each a parameter or a constant of `consts`; PDDLError at `line` otherwise."""
    if decl.arity != len(args):
        raise PDDLError(
            f"action {action}: {what} has {len(args)} arguments, {decl.name} takes {decl.arity}",
            line,
        )
    _check_constants(action, args, consts, line)


def _check_constants(action: str, args: tuple[str, ...], consts: set[str], line: int) -> None:
    for arg in args:
        if not arg.startswith("?") and arg not in consts:
            raise PDDLError(f"action {action}: {arg} is neither a parameter nor a constant", line)


def parse_problem(text: str, domain: Domain | None = None) -> Problem:
    """Parse a PDDL problem; with `domain`, also check predicates, arities and types."""
    root = _read(text)
    name = _header(root, "problem")
    domain_name = ""
    objects: dict[str, list[str]] = {}
    init: set[Atom] = set()
    values: dict[Atom, int] = {}
    minimize_cost = False
    goal: list[Literal] = []
    for key, sec in _sections(root, "a problem section"):
        if key == ":domain":
            if len(sec.items) != 2:
                raise PDDLError("expected (:domain name)", sec.line)
            domain_name = _checked(_name(sec.items[1], "a domain name"), sec.line, "domain name")
        elif key == ":requirements":
            _requirements(sec)
        elif key == ":objects":
            for oname, otype, line in _typed_list(
                sec.items[1:], variables=False, line=sec.line, where="objects"
            ):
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
                    fn, value = _function_value(lit_node)
                    if fn.predicate != TOTAL_COST:
                        values[fn] = value
                    continue
                atom = _atom(lit_node)
                if not atom.is_ground:
                    raise PDDLError(f"initial atom {atom} has a variable", lit_node.line)
                init.add(atom)
        elif key == ":goal":
            if len(sec.items) != 2:
                raise PDDLError("expected (:goal formula)", sec.line)
            goal = _literals(sec.items[1], "a goal")
        elif key == ":metric":
            minimize_cost = _metric(sec)
        else:
            raise PDDLError(f"section {key} is not supported", sec.line)
    if not domain_name:
        raise PDDLError("problem has no (:domain ...)", root.line)
    # An object declared both untyped and typed keeps only the real types.
    objs = tuple(
        (o, tuple(t for t in ts if t != ROOT_TYPE) or (ROOT_TYPE,)) for o, ts in objects.items()
    )
    problem = Problem(
        name,
        domain_name,
        objs,
        frozenset(init),
        tuple(goal),
        tuple(sorted(values.items())),
        minimize_cost,
    )
    if domain is not None:
        check_problem(problem, domain)
    return problem


def _function_value(node: _List) -> tuple[Atom, int]:
    """`(= (f a b) 3)` in `:init`: a static function's value (costs only)."""
    if len(node.items) != 3 or not isinstance(node.items[1], _List):
        raise PDDLError("expected (= (function args) value)", node.line)
    fn = _atom(node.items[1])
    if not fn.is_ground:
        raise PDDLError(f"initial value of {fn} has a variable", node.line)
    value = node.items[2]
    if not isinstance(value, _Tok):
        raise PDDLError("an initial function value must be a number", node.line)
    return fn, _cost_number(value.text, value.line)


def _metric(sec: _List) -> bool:
    """`(:metric minimize (total-cost))`; any other metric is rejected."""
    if (
        len(sec.items) == 3
        and isinstance(sec.items[1], _Tok)
        and sec.items[1].text == "minimize"
        and isinstance(sec.items[2], _List)
        and len(sec.items[2].items) == 1
        and isinstance(sec.items[2].items[0], _Tok)
        and sec.items[2].items[0].text == TOTAL_COST
    ):
        return True
    raise PDDLError(
        "only (:metric minimize (total-cost)) is supported (other metrics need numeric fluents)",
        sec.line,
    )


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
            _check_ground(f"{what} {atom}", atom, preds, "predicate", known, name_variables=True)
    funcs = {f.name: f for f in domain.functions}
    for fn, _ in problem.function_values:
        _check_ground(f"initial value of {fn}", fn, funcs, "function", known, name_variables=False)


def _check_ground(
    where: str,
    atom: Atom,
    decls: Mapping[str, Predicate],
    kind: str,
    known: Mapping[str, object],
    name_variables: bool,
) -> None:
    """Nothing if `atom` is of a `kind` declared in `decls`, with its arity, over `known`
    objects; else PDDLError naming `where`. With `name_variables`, a `?x` is named as a
    variable rather than as an unknown object."""
    decl = decls.get(atom.predicate)
    if decl is None:
        raise PDDLError(f"{where}: unknown {kind} {atom.predicate}")
    if decl.arity != len(atom.args):
        raise PDDLError(f"{where}: {decl.name} takes {decl.arity} arguments")
    for a in atom.args:
        if name_variables and a.startswith("?"):
            raise PDDLError(f"{where}: variables are not allowed")
        if a not in known:
            raise PDDLError(f"{where}: unknown object {a}")


def parse_literals(text: str) -> list[Literal]:
    """Parse a goal written as PDDL literals: `(on a b)`, `(and (on a b) (not (p c)))`, or
    several literals side by side."""
    stripped = text.strip()
    if not stripped:
        raise PDDLError("empty goal", 1)
    # the closing parenthesis on a line of its own: a trailing `; comment` does not hide it
    root = _read(f"({stripped}\n)")
    out: list[Literal] = []
    for item in root.items:
        out.extend(_literals(item, "a goal literal"))
    for lit in out:
        if not lit.atom.is_ground:
            raise PDDLError(f"goal {lit} has a variable; name objects instead", 1)
    return out
