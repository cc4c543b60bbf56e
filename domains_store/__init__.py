"""The knowledge model, its PDDL and JSON forms, and (in `domains_store.db`) its versioned store
and job queue; with what the API and the workers both need: the settings, the validation of
goals and demonstrations, the table of methods, and where pictures are kept. It imports
neither."""

from domains_store.model import (
    ROOT_TYPE,
    Action,
    Atom,
    Domain,
    GroundAction,
    KnowledgeBase,
    Literal,
    MetaAction,
    MetaStep,
    Param,
    Position,
    Predicate,
    Problem,
    TypeDef,
    TypeHierarchy,
    neg,
    pos,
)
from domains_store.names import InvalidName, check_name
from domains_store.pddl_parse import PDDLError, parse_domain, parse_literals, parse_problem
from domains_store.pddl_render import render_domain, render_knowledge, render_problem
from domains_store.serialize import (
    content_hash,
    domain_hash,
    dumps,
    kb_from_dict,
    kb_to_dict,
    loads,
)

__all__ = [
    "ROOT_TYPE",
    "Action",
    "Atom",
    "Domain",
    "GroundAction",
    "InvalidName",
    "KnowledgeBase",
    "Literal",
    "MetaAction",
    "MetaStep",
    "PDDLError",
    "Param",
    "Position",
    "Predicate",
    "Problem",
    "TypeDef",
    "TypeHierarchy",
    "check_name",
    "content_hash",
    "domain_hash",
    "dumps",
    "kb_from_dict",
    "kb_to_dict",
    "loads",
    "neg",
    "parse_domain",
    "parse_literals",
    "parse_problem",
    "pos",
    "render_domain",
    "render_knowledge",
    "render_problem",
]
