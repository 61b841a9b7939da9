"""Foundations that every other layer may use: the errors shown to users (errors), files written
whole or not at all (atomic), where the checkout is (checkout) and the project's cache folder
(cache). This layer imports nothing of the package beyond itself."""
