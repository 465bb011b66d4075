"""Prints a scenario file's run as arguments of tests/win64/master.c's `run` mode:
STOP STEP NAME=VALUE ... NAME=step:T:FROM:TO, enumeration items as their numbers.

usage: python3 scenario_args.py SCENARIO.toml modelDescription.xml
"""
import re
import sys
import tomllib
import xml.etree.ElementTree as ET


def item_number(sv, md, item):
    """The number of an enumeration item: from the declared type, or from the variable's
    description ("1 = ideal_source (...); 2 = fixed_pump ...") for an Integer variable."""
    enum = sv.find("Enumeration")
    if enum is not None:
        for t in md.iter("SimpleType"):
            if t.get("name") == enum.get("declaredType"):
                return [i.get("name") for i in t.iter("Item")].index(item) + 1
    for number, name in re.findall(r"(\d+) = (\w+)", sv.get("description", "")):
        if name == item:
            return int(number)
    sys.exit(f"{sv.get('name')}: no item {item} in modelDescription.xml")


def main():
    scenario = tomllib.load(open(sys.argv[1], "rb"))
    md = ET.parse(sys.argv[2]).getroot()
    svs = {sv.get("name"): sv for sv in md.iter("ScalarVariable")}
    args = [repr(float(scenario["stop_time"])), repr(float(scenario["output_interval"]))]
    for name, value in scenario.get("parameters", {}).items():
        if isinstance(value, str):
            value = item_number(svs[name], md, value)
        args.append(f"{name}={value!r}")
    for name, value in scenario.get("inputs", {}).items():
        if isinstance(value, dict):
            if value.get("shape") != "step":
                sys.exit(f"{name}: only constant and step inputs are supported here")
            args.append(f"{name}=step:{value['time']!r}:{value['from']!r}:{value['to']!r}")
        else:
            args.append(f"{name}={value!r}")
    print(" ".join(args))


main()
