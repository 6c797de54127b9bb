"""What each command runs, as library functions that return data: analyze, simulate,
certify, stress, compare, sensitivity, place."""
