"""Which campaign labels the signature matrix can tell apart ("right group named").

The campaign names faults by what it injects: ``sensor:<output>``,
``actuator:<input>``, ``switch:<junction>`` and ``component:<parameter>``
(a base parameter of the model file). The fault signature matrix
(:func:`diagnosis.fault_signatures`, structural and numeric, across modes)
names component faults by element (``component:<element>``). This module
maps one onto the other once per campaign and answers, per label: its group
(the signature faults that cannot be told apart from it, across modes), and
whether it is isolable (its group is itself).

A base parameter maps onto every element whose value reads it, directly or
through a derived parameter (``R`` -> the element of value ``Rh = R/(rho g)``);
a parameter that reads into several elements can only be told apart as far
as those elements can. A named label is in the *right group* when one of
the signature faults it maps to is in the truth's group.
"""
from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["Isolability", "isolability"]


@dataclass
class Isolability:
    """Groups of campaign labels (plain data, pickles).

    Attributes
    ----------
    signature_names : dict
        Campaign label -> the signature-matrix faults it maps to.
    groups : dict
        Signature fault -> its group across modes (itself when isolable).
    isolable_faults : list of str
        Signature faults isolable from every other (detectable ones).
    """

    signature_names: dict = field(default_factory=dict)
    groups: dict = field(default_factory=dict)
    isolable_faults: list = field(default_factory=list)

    def group(self, label: str) -> set:
        """Signature faults that cannot be told apart from ``label``."""
        out: set = set()
        for n in self.signature_names.get(label, [label]):
            out |= set(self.groups.get(n, [n]))
        return out

    def isolable(self, label: str) -> bool:
        """``label`` maps onto exactly one signature fault, isolable from every other."""
        names = self.signature_names.get(label, [label])
        return len(names) == 1 and names[0] in self.isolable_faults

    def same_group(self, named: str, truth: str) -> bool:
        """The named label reaches the truth's group."""
        if named == truth:
            return True
        return bool(set(self.signature_names.get(named, [named])) & self.group(truth))


def _base_parameters(model, name: str, seen=None) -> set:
    """Base (not derived) parameters a parameter's value reads."""
    seen = set() if seen is None else seen
    if name in seen or name not in model.parameters:
        return set()
    seen.add(name)
    p = model.parameters[name]
    if not getattr(p, "derived", False):
        return {name}
    out: set = set()
    by_symbol = {q.symbol: q.name for q in model.parameters.values()}
    for s in getattr(p.expr, "free_symbols", ()):
        if s in by_symbol:
            out |= _base_parameters(model, by_symbol[s], seen)
    return out


def isolability(model, scheme: str = "dos") -> Isolability:
    """The label groups of ``model`` (a :class:`bondgraph.BondGraph`) across modes."""
    from diagnosis import fault_signatures

    fs = fault_signatures(model, scheme=scheme)
    groups: dict = {}
    for g in fs.groups(None):
        for n in g:
            groups[n] = list(g)
    out = Isolability(groups=groups, isolable_faults=list(fs.isolable(None)))
    by_symbol = {q.symbol: q.name for q in model.parameters.values()}
    for f in fs.faults:
        if f.kind != "component":
            out.signature_names.setdefault(f.name, []).append(f.name)
            continue
        reads: set = set()
        if f.parameter is not None:
            reads = _base_parameters(model, f.parameter)
        else:
            el = model.elements.get(f.target) if hasattr(model, "elements") else None
            for s in getattr(getattr(el, "value", None), "free_symbols", ()):
                if s in by_symbol:
                    reads |= _base_parameters(model, by_symbol[s])
        for p in sorted(reads):
            lst = out.signature_names.setdefault(f"component:{p}", [])
            if f.name not in lst:
                lst.append(f.name)
    return out
