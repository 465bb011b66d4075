// The log categories of the generic FMI layer; build.rs includes this file to declare them in
// modelDescription.xml, so the XML and the code use one list. (name, description)
pub const LOG_CATEGORIES: &[(&str, &str)] = &[
    (
        "logEvents",
        "mode switches: stick-slip, end stops, spool limits",
    ),
    ("logStatusWarning", "calls that returned fmi2Warning"),
    ("logStatusDiscard", "steps that returned fmi2Discard"),
    (
        "logStatusError",
        "calls that returned fmi2Error: bad arguments, illegal call order",
    ),
    ("logStatusFatal", "calls that returned fmi2Fatal"),
    ("logAll", "every message, including informational ones"),
];
