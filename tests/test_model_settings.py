"""flexchain_tools.model.model_settings: the index variables of inputs/model.settings as numbers."""
import pytest

from flexchain_tools.core.errors import UserError
from flexchain_tools.model.model_settings import read_model_settings


def test_the_seed_file_with_its_substitutions():
    model = read_model_settings()
    assert model["kn"] == 1e6 and model["d0"] == 0.002 and model["theta0"] == 140.0
    # k_nt2 and k_c are ${kn}; mu_s and mu_r are ${mu}
    assert model["k_nt2"] == model["k_c"] == model["kn"]
    assert model["mu_s"] == model["mu_r"] == model["mu"] == 0.5
    assert "contact_model" not in model          # a string variable, not an index one


def test_overrides_act_before_substitution_like_var():
    model = read_model_settings(overrides={"kn": 2e6, "mu": "0.3", "mu_r": 0.1})
    assert model["kn"] == model["k_nt2"] == model["k_c"] == 2e6
    assert model["mu_s"] == 0.3 and model["mu_r"] == 0.1


def test_first_definition_wins_and_text_stays_text(tmp_path):
    path = tmp_path / "settings"
    path.write_text("variable a index 1.5   # comment\n"
                    "variable a index 2\n"
                    "variable name index ${a}x\n"
                    "variable s string \"not read\"\n"
                    "  variable b   index  ${a}\n")
    assert read_model_settings(path) == {"a": 1.5, "name": "1.5x", "b": 1.5}


@pytest.mark.parametrize("text, message", [
    ("variable a index ${b}\n", r"settings:1: \$\{b\} is used before it is defined"),
    ("variable a index 1 2 3\n", r"settings:1: index variable a has '1 2 3'"),
])
def test_errors_name_the_line(tmp_path, text, message):
    path = tmp_path / "settings"
    path.write_text(text)
    with pytest.raises(UserError, match=message):
        read_model_settings(path)


def test_a_missing_file_is_a_user_error(tmp_path):
    with pytest.raises(UserError, match="cannot read the model settings"):
        read_model_settings(tmp_path / "none")
