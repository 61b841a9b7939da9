"""Sub-commands of scripts/flexchain: the top layer, a thin shell of options and printing over
the layers below (studies, benchmark, running, measure, model, core), any of which it may import."""
