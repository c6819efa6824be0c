# The unit file is added by the service work (issue 5); nothing to build here yet.
