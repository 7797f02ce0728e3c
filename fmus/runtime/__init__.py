"""What runs inside an FMU: the model spec format and the generic pythonfmu slave.

Standard library and pythonfmu only (plus the wrapped core), because this package
is shipped in every FMU's resources and must not pull in the build machinery.
"""
